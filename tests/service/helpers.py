"""Shared helpers of the service tests: the fixture map and a readiness wait."""

from __future__ import annotations

import copy
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import httpx
from fastapi.testclient import TestClient

# A small floor written for these tests: two offices and a kitchen on two corridors.
FLOOR: dict[str, Any] = {
    "id": "test-floor",
    "nodes": [
        {"id": "O-1", "type": "office", "name": "office-1", "x": 0.0, "y": 0.0},
        {"id": "O-2", "type": "office", "name": "office-2", "x": 2.0, "y": 0.0},
        {"id": "C-1", "type": "corridor", "x": 1.0, "y": 1.0},
        {"id": "C-2", "type": "corridor", "x": 3.0, "y": 1.0},
        {"id": "K-1", "type": "kitchen", "x": 3.0, "y": 2.0},
    ],
    "edges": [
        {"source": "O-1", "behavior": "oor", "target": "C-1"},
        {"source": "O-2", "behavior": "ool", "target": "C-1"},
        {"source": "C-1", "behavior": "cf", "target": "C-1",
         "landmarks": [{"type": "vase", "side": "left"}]},
        {"source": "C-1", "behavior": "ior", "target": "O-2"},
        {"source": "C-1", "behavior": "lt", "target": "C-2"},
        {"source": "C-2", "behavior": "rt", "target": "C-1"},
        {"source": "C-2", "behavior": "iol", "target": "K-1"},
        {"source": "K-1", "behavior": "oor", "target": "C-2"},
    ],
}


def floor(map_id: str = "test-floor") -> dict[str, Any]:
    doc = copy.deepcopy(FLOOR)
    doc["id"] = map_id
    return doc


def wait_ready(client: TestClient, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if client.get("/readyz").status_code == 200:
            return
        time.sleep(0.01)
    raise AssertionError(f"service not ready after {timeout_s}s: {client.get('/readyz').text}")


def same_map(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal as maps (defaults such as empty landmark lists filled in)."""
    from app.maps.schema import NavMap
    return NavMap.model_validate(a) == NavMap.model_validate(b)


@contextmanager
def live_server(app: Any, *, timeout_s: float = 15.0) -> Iterator[str]:
    """Run ``app`` under a real uvicorn on a free loopback port, in a thread; yield its URL."""
    import uvicorn

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_config=None,
                            access_log=False, lifespan="on")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + timeout_s
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise AssertionError("uvicorn did not start")
        time.sleep(0.02)
    url = f"http://127.0.0.1:{port}"
    try:
        while time.monotonic() < deadline:
            if httpx.get(f"{url}/readyz", timeout=2).status_code == 200:
                break
            time.sleep(0.02)
        yield url
    finally:
        server.should_exit = True
        thread.join(timeout_s)
