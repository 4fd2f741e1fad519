"""Shared helpers of the service tests: the fixture map and a readiness wait."""

from __future__ import annotations

import copy
import time
from typing import Any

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
