"""/healthz, /readyz, /metrics, /models, the request log, and unknown routes."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from service.doubles import FirstValidPlannerDouble
from service.helpers import floor, wait_ready


def test_healthz(client: TestClient) -> None:
    assert client.get("/healthz").json() == {"status": "ok"}


def test_healthz_and_readyz_answer_head(client: TestClient) -> None:
    for path in ("/healthz", "/readyz"):
        r = client.head(path)
        assert r.status_code == 200 and r.content == b"", path
    assert client.get("/readyz").json() == {"status": "ready", "model": True, "maps": True}


def test_readyz_is_503_while_the_map_store_does_not_answer(
        client: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    from app.service.store import MapStoreUnavailable

    def down(*args: object) -> int:
        raise MapStoreUnavailable("NAVPLAN_DB_PATH=/x: disk I/O error")

    store = client.app.state.navplan.catalog.store  # type: ignore[attr-defined]
    monkeypatch.setattr(store, "count", down)
    monkeypatch.setattr(store, "list", down)
    r = client.get("/readyz")
    assert r.status_code == 503 and r.json()["status"] == "failed"
    assert "/x" not in r.text  # the logs name the file, not the answer
    assert client.head("/readyz").status_code == 503
    assert client.get("/healthz").status_code == 200  # alive, just not ready
    assert client.get("/maps").status_code == 503
    assert client.get("/maps").json()["error"] == "map_store_unavailable"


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
    assert info == {
        'navplan_model_info{maps="all",name="first-valid-test-double",version="0"}': 1.0}
    steps = _samples(text, "navplan_plan_decode_steps_count")
    assert steps == {"navplan_plan_decode_steps_count": 1.0}


def test_metric_methods_come_from_a_fixed_set_and_no_created_series(client: TestClient
                                                                    ) -> None:
    client.request("FOOBAR", "/plan")
    client.request("BREW", "/healthz")
    client.request("PATCH", "/plan")
    text = client.get("/metrics").text
    reqs = _samples(text, "navplan_http_requests_total{")
    assert reqs['navplan_http_requests_total{method="other",route="/plan",status="405"}'] == 1.0
    assert reqs['navplan_http_requests_total{method="other",route="/healthz",status="405"}'] \
        == 1.0
    assert reqs['navplan_http_requests_total{method="PATCH",route="/plan",status="405"}'] == 1.0
    assert "FOOBAR" not in text and "BREW" not in text
    assert "_created" not in text


def test_every_route_counts_under_its_own_template(make_app: Callable[..., FastAPI]) -> None:
    with TestClient(make_app(max_body_bytes=1024)) as c:
        wait_ready(c)
        for path in ("/docs", "/redoc", "/openapi.json", "/static/app.js", "/maps/test-floor",
                     "/no/such/route"):
            c.get(path)
        big = b'{"instruction": "' + b"x" * 2000 + b'"}'
        assert c.post("/plan", content=big).status_code == 413
        assert c.post("/maps/test-floor/routes", content=big).status_code == 413
        reqs = _samples(c.get("/metrics").text, "navplan_http_requests_total{")
    counted = {(k.split('route="')[1].split('"')[0], k.split('status="')[1].split('"')[0])
               for k in reqs}
    assert {("/docs", "200"), ("/redoc", "200"), ("/openapi.json", "200"), ("/static", "200"),
            ("/maps/{map_id}", "200"), ("/plan", "413"),
            ("/maps/{map_id}/routes", "413")} <= counted
    assert [status for route, status in counted if route == "<unmatched>"] == ["404"]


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


def test_a_405_names_the_methods_the_path_allows(client: TestClient) -> None:
    assert client.put("/plan").headers["allow"] == "POST"
    assert client.post("/healthz").headers["allow"] == "GET, HEAD"
    allowed = client.patch("/maps/test-floor").headers["allow"].split(", ")
    assert {"GET", "HEAD", "PUT", "DELETE"} <= set(allowed)


def test_head_is_answered_wherever_get_is(client: TestClient) -> None:
    for path in ("/maps", "/maps/test-floor", "/metrics", "/models", "/"):
        got, head = client.get(path), client.head(path)
        assert head.status_code == got.status_code == 200, path
        assert head.content == b"" and head.headers["content-type"] == \
            got.headers["content-type"], path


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
        assert r.json()["problems"] == [{"location": "body.instruction", "severity": "error",
                                         "message": "the instruction has no words the model "
                                                    "knows"}]
        r = c.post("/plan/batch", json={"requests": [{**body, "instruction": "go"}, body]})
        assert [i["error"]["problems"][0]["location"] for i in r.json()["results"][1:]] == [
            "body.requests[1].instruction"]
        r = c.post("/plan", json={**body, "instruction": "go", "beam_size": 3})
        assert r.status_code == 422 and r.json()["problems"][0]["location"] == "body.start"
