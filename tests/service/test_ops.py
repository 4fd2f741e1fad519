"""/healthz, /readyz, /metrics, /models, the request log, and unknown routes."""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.service.main import create_app
from app.service.settings import Settings
from service.doubles import FirstValidPlannerDouble
from service.helpers import floor, wait_ready


def test_healthz(client: TestClient) -> None:
    assert client.get("/healthz").json() == {"status": "ok"}


def test_readyz_is_503_until_the_model_is_loaded(make_settings: Callable[..., Settings]) -> None:
    release = threading.Event()

    def slow_factory(directory: Path) -> FirstValidPlannerDouble:
        release.wait(10)
        return FirstValidPlannerDouble()

    app = create_app(make_settings(), translator_factory=slow_factory)
    with TestClient(app) as c:
        assert c.get("/healthz").status_code == 200
        r = c.get("/readyz")
        assert r.status_code == 503 and r.json()["status"] == "loading"
        p = c.post("/plan", json={"map_id": "test-floor", "start": "O-1", "instruction": "go"})
        assert p.status_code == 503 and p.json()["error"] == "model_not_ready"
        assert c.get("/maps").status_code == 200  # maps work while the model loads
        release.set()
        wait_ready(c)
        assert c.get("/readyz").json() == {"status": "ready", "model": True, "maps": True}


def test_a_model_that_fails_to_load_keeps_readyz_503(
        make_settings: Callable[..., Settings], tmp_path: Path) -> None:
    app = create_app(make_settings(model_dir=None, model_store=tmp_path / "empty"))
    with TestClient(app) as c:
        for _ in range(500):
            if c.get("/readyz").json()["status"] != "loading":
                break
            time.sleep(0.01)
        r = c.get("/readyz")
        assert r.status_code == 503 and r.json()["status"] == "failed"
        assert "default" in r.json()["detail"]  # names the missing model_store/default
        assert c.get("/healthz").status_code == 200
        assert c.get("/models").status_code == 503


def test_models_shows_name_version_config_and_card(make_app: Callable[..., FastAPI],
                                                   tmp_path: Path) -> None:
    model = tmp_path / "model"
    (model / "config.json").write_text(json.dumps({"hidden": 128}), encoding="utf-8")
    (model / "metrics.json").write_text(json.dumps({"dev": {"em": 0.5}}), encoding="utf-8")
    (model / "card.md").write_text("# a card\n", encoding="utf-8")
    with TestClient(make_app()) as c:
        wait_ready(c)
        body = c.get("/models").json()
    assert body["name"] == "first-valid-test-double" and body["version"] == "0"
    assert body["config"] == {"hidden": 128} and body["metrics"] == {"dev": {"em": 0.5}}
    assert body["card"] == "# a card\n" and body["inference"] in ("threads", "batch")


def _samples(text: str, name: str) -> dict[str, float]:
    out = {}
    for line in text.splitlines():
        if line.startswith(name):
            key, value = line.rsplit(" ", 1)
            out[key] = float(value)
    return out


def test_metrics_have_the_issue_names_and_no_map_ids(client: TestClient) -> None:
    secret = "a-very-private-instruction-text"
    client.post("/maps", json=floor("private-floor-id"))
    client.post("/plan", json={"map_id": "private-floor-id", "start": "O-1",
                               "instruction": secret})
    client.get("/maps/private-floor-id")
    client.get("/maps/unknown-floor")
    r = client.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    text = r.text
    for name in ("navplan_http_requests_total", "navplan_http_request_duration_seconds_bucket",
                 "navplan_plan_inference_seconds_bucket", "navplan_plan_decode_steps_bucket",
                 "navplan_maps_loaded", "navplan_model_info"):
        assert f"\n{name}" in text, name
    assert "private-floor-id" not in text and secret not in text and "unknown-floor" not in text
    reqs = _samples(text, "navplan_http_requests_total{")
    assert reqs['navplan_http_requests_total{method="GET",route="/maps/{map_id}",status="404"}'] \
        == 1.0
    assert reqs['navplan_http_requests_total{method="POST",route="/plan",status="200"}'] == 1.0
    assert _samples(text, "navplan_maps_loaded") == {"navplan_maps_loaded": 2.0}
    info = _samples(text, "navplan_model_info")
    assert info == {'navplan_model_info{name="first-valid-test-double",version="0"}': 1.0}
    steps = _samples(text, "navplan_plan_decode_steps_count")
    assert steps == {"navplan_plan_decode_steps_count": 1.0}


def test_one_json_log_line_per_request_with_latency(client: TestClient,
                                                    caplog: pytest.LogCaptureFixture) -> None:
    from app.service.logging import JsonFormatter
    with caplog.at_level(logging.INFO, logger="navplan.access"):
        client.get("/healthz")
        client.get("/maps/nope")
    lines = [json.loads(JsonFormatter().format(r)) for r in caplog.records
             if r.name == "navplan.access"]
    assert [(x["route"], x["status"]) for x in lines] == [("/healthz", 200),
                                                          ("/maps/{map_id}", 404)]
    assert all(x["event"] == "request" and x["latency_ms"] > 0 for x in lines)


def test_unknown_route_is_a_json_404(client: TestClient) -> None:
    r = client.get("/no/such/route")
    assert r.status_code == 404 and r.json()["error"] == "not_found"
    r = client.delete("/plan")
    assert r.status_code == 405 and r.json()["error"] == "method_not_allowed"


def test_unexpected_errors_are_500_without_a_traceback(make_app: Callable[..., FastAPI]) -> None:
    class Broken(FirstValidPlannerDouble):
        def plan(self, *args, **kwargs):  # type: ignore[no-untyped-def]
            if kwargs.get("beam_size") == 2:
                raise RuntimeError("boom inside the model")
            return super().plan(*args, **kwargs)

    with TestClient(make_app(Broken()), raise_server_exceptions=False) as c:
        wait_ready(c)
        r = c.post("/plan", json={"map_id": "test-floor", "start": "O-1", "instruction": "go",
                                  "beam_size": 2})
    assert r.status_code == 500
    assert r.json() == {"error": "internal_error", "detail": "internal error; see the logs",
                        "problems": []}
    assert "boom" not in r.text and "Traceback" not in r.text


def test_translator_input_errors_are_422_not_500(make_app: Callable[..., FastAPI]) -> None:
    from app.translator.errors import EmptyInstruction, UnknownStart

    class Picky(FirstValidPlannerDouble):
        def plan(self, navmap, start, instruction, *, beam_size=1):  # type: ignore[no-untyped-def]
            if instruction == "empty after preprocessing":
                raise EmptyInstruction("the instruction has no words the model knows")
            if beam_size == 3:
                raise UnknownStart(start, navmap.id)
            return super().plan(navmap, start, instruction, beam_size=beam_size)

    with TestClient(make_app(Picky())) as c:
        wait_ready(c)
        body = {"map_id": "test-floor", "start": "O-1", "instruction": "empty after preprocessing"}
        r = c.post("/plan", json=body)
        assert r.status_code == 422 and r.json()["error"] == "empty_instruction"
        r = c.post("/plan", json={**body, "instruction": "go", "beam_size": 3})
        assert r.status_code == 422 and r.json()["problems"][0]["location"] == "body.start"
