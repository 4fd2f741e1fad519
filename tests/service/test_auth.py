"""Bearer token on writes when NAVPLAN_API_TOKEN is set; reads and /plan stay open."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

import app.service.deps as deps
from service.helpers import floor, wait_ready

TOKEN = "s3cret-token"


@pytest.fixture
def secured(make_app: Callable[..., FastAPI]) -> Iterator[TestClient]:
    with TestClient(make_app(api_token=TOKEN)) as c:
        wait_ready(c)
        yield c


def auth(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def test_writes_without_a_token_are_401(secured: TestClient) -> None:
    for r in (secured.post("/maps", json=floor("f2")),
              secured.put("/maps/f2", json=floor("f2")),
              secured.delete("/maps/f2"),
              secured.post("/maps/f2/routes", json={"routes": [{"plan": "O-1"}]}),
              secured.delete("/maps/f2/routes")):
        assert r.status_code == 401
        assert r.headers["www-authenticate"] == "Bearer"
        assert r.json()["error"] == "unauthorized"
    assert [m["id"] for m in secured.get("/maps").json()] == ["test-floor"]


def test_wrong_token_or_scheme_is_401(secured: TestClient) -> None:
    assert secured.post("/maps", json=floor("f2"), headers=auth("nope")).status_code == 401
    assert secured.post("/maps", json=floor("f2"),
                        headers=auth(TOKEN + "x")).status_code == 401
    basic = {"Authorization": f"Basic {TOKEN}"}
    assert secured.post("/maps", json=floor("f2"), headers=basic).status_code == 401


def test_right_token_writes(secured: TestClient) -> None:
    assert secured.post("/maps", json=floor("f2"), headers=auth(TOKEN)).status_code == 201
    assert secured.put("/maps/f2", json=floor("f2"), headers=auth(TOKEN)).status_code == 200
    assert secured.delete("/maps/f2", headers=auth(TOKEN)).status_code == 204


def test_reads_and_plans_stay_open(secured: TestClient) -> None:
    assert secured.get("/maps").status_code == 200
    assert secured.get("/maps/test-floor").status_code == 200
    r = secured.post("/plan", json={"map_id": "test-floor", "start": "O-1", "instruction": "go"})
    assert r.status_code == 200


def test_token_is_compared_in_constant_time(secured: TestClient,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[tuple[bytes, bytes]] = []
    real = deps.hmac.compare_digest

    def spy(a: bytes, b: bytes) -> bool:
        seen.append((a, b))
        return real(a, b)
    monkeypatch.setattr(deps.hmac, "compare_digest", spy)
    assert secured.post("/maps", json=floor("f2"), headers=auth("guess")).status_code == 401
    assert seen == [(b"guess", TOKEN.encode())]


def test_open_writes_log_a_warning_at_start(make_app: Callable[..., FastAPI],
                                            caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="navplan"), TestClient(make_app()):
        pass
    assert any("NAVPLAN_API_TOKEN is not set" in r.getMessage() for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="navplan"), TestClient(
            make_app(api_token=TOKEN)):
        pass
    assert not any("NAVPLAN_API_TOKEN" in r.getMessage() for r in caplog.records)
