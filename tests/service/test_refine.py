"""``POST /maps/{id}/refine``: the fine map stored under a new id, its errors and its auth;
and the web page's button for it."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.maps.schema import NavMap
from app.refine import refine_map
from app.refine.orient import refine_layout
from service.helpers import wait_ready
from service.test_web import browse
from service.test_web import pytestmark as needs_chromium

MAPS = Path(__file__).resolve().parents[2] / "maps"

ROUTES = ["O-1 oor C-1 cf C-1 ior O-2",
          "O-1 oor C-1 cf C-1 cf C-1 lt C-2 iol K-1",
          "K-1 oor C-2 rt C-1 cf C-1 iol O-2"]
CLASHING = ["O-1 oor C-1 cf C-1 ior O-2", "O-1 oor C-1 cf C-1 cf C-1 ior O-2"]


def floor_with_routes(map_id: str, routes: list[str]) -> dict[str, Any]:
    """A place-level floor holding exactly the steps of ``routes``, with them as routes."""
    kinds = {"O": "office", "K": "kitchen", "C": "corridor"}
    nodes: set[str] = set()
    edges: set[tuple[str, str, str]] = set()
    for plan in routes:
        t = plan.split()
        nodes.update(t[0::2])
        edges.update((t[k - 1], t[k], t[k + 1]) for k in range(1, len(t), 2))
    return {"id": map_id, "nodes": [{"id": n, "type": kinds[n[0]]} for n in sorted(nodes)],
            "edges": [{"source": s, "behavior": b, "target": d} for s, b, d in sorted(edges)],
            "routes": [{"plan": p} for p in routes]}


def test_refine_stores_the_fine_map_under_id_fine(client: TestClient) -> None:
    doc = floor_with_routes("floor-r", ROUTES)
    assert client.post("/maps", json=doc).status_code == 201
    r = client.post("/maps/floor-r/refine")
    assert r.status_code == 201, r.text
    assert r.headers["location"] == "/maps/floor-r-fine"
    body = r.json()
    assert body["id"] == "floor-r-fine" and body["granularity"] == "fine-grained"
    assert body["routes"] == 0 and body["read_only"] is False and body["warnings"] == []
    stored = client.get("/maps/floor-r-fine").json()
    want = refine_map(NavMap.model_validate(doc)).map.model_dump(exclude_none=True)
    assert stored == {**want, "id": "floor-r-fine"}
    assert client.get("/maps/floor-r").json()["routes"] == doc["routes"]  # the source stays
    plan = client.post("/plan", json={"map_id": "floor-r-fine", "start": "O-1",
                                      "instruction": "go"})
    assert plan.status_code == 200, plan.text


def test_an_id_can_be_given_and_a_taken_one_is_409(client: TestClient) -> None:
    assert client.post("/maps", json=floor_with_routes("floor-r", ROUTES)).status_code == 201
    r = client.post("/maps/floor-r/refine", params={"id": "floor-r-positions"})
    assert r.status_code == 201 and r.json()["id"] == "floor-r-positions"
    again = client.post("/maps/floor-r/refine", params={"id": "floor-r-positions"})
    assert again.status_code == 409 and again.json()["error"] == "map_exists"
    bundled = client.post("/maps/floor-r/refine", params={"id": "test-floor"})
    assert bundled.status_code == 409
    bad = client.post("/maps/floor-r/refine", params={"id": "no spaces"})
    assert bad.status_code == 422 and bad.json()["error"] == "invalid_request"


def test_contradicting_routes_are_422_naming_each_route_and_store_nothing(
        client: TestClient) -> None:
    assert client.post("/maps", json=floor_with_routes("clash", CLASHING)).status_code == 201
    r = client.post("/maps/clash/refine")
    assert r.status_code == 422 and r.json()["error"] == "invalid_map"
    problems = r.json()["problems"]
    assert [p["location"] for p in problems] == ["routes[0]", "routes[1]"]
    assert problems[0]["message"] == ("1 cf step along C-1 from the door of O-1 to the door "
                                      "of O-2")
    assert problems[1]["message"].startswith("2 cf steps along C-1")
    assert client.get("/maps/clash-fine").status_code == 404


def test_a_map_without_routes_is_422_and_an_unknown_one_404(client: TestClient) -> None:
    r = client.post("/maps/test-floor/refine")  # bundled, no routes
    assert r.status_code == 422
    assert r.json()["problems"][0]["location"] == "routes"
    assert "no driven routes" in r.json()["problems"][0]["message"]
    missing = client.post("/maps/nowhere/refine")
    assert missing.status_code == 404 and missing.json()["error"] == "map_not_found"


def test_a_fine_map_is_not_refined_again(client: TestClient) -> None:
    assert client.post("/maps", json=floor_with_routes("floor-r", ROUTES)).status_code == 201
    assert client.post("/maps/floor-r/refine").status_code == 201
    fine = client.get("/maps/floor-r-fine").json()
    fine["routes"] = [{"plan": "O-1"}]
    assert client.put("/maps/floor-r-fine", json=fine).status_code == 200
    r = client.post("/maps/floor-r-fine/refine")
    assert r.status_code == 422 and "fine-grained already" in r.json()["problems"][0]["message"]


TOKEN = "refine-token"


@pytest.mark.parametrize("headers", [{}, {"Authorization": "Bearer wrong"}])
def test_refine_needs_the_write_token_when_one_is_set(make_app: Callable[..., FastAPI],
                                                      headers: dict[str, str]) -> None:
    right = {"Authorization": f"Bearer {TOKEN}"}
    with TestClient(make_app(api_token=TOKEN)) as c:
        wait_ready(c)
        assert c.post("/maps", json=floor_with_routes("floor-r", ROUTES),
                      headers=right).status_code == 201
        r = c.post("/maps/floor-r/refine", headers=headers)
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert c.get("/maps/floor-r-fine").status_code == 404
        assert c.post("/maps/floor-r/refine", headers=right).status_code == 201


@needs_chromium
def test_the_page_offers_refine_on_a_place_level_map_with_routes(
        make_app: Callable[..., FastAPI]) -> None:
    with browse(make_app()) as page:
        base = page.url.rstrip("/")
        assert page.request.post(f"{base}/maps", data=floor_with_routes("floor-r", ROUTES)
                                 ).status == 201
        assert page.request.post(f"{base}/maps", data=floor_with_routes("clash", CLASHING)
                                 ).status == 201
        page.reload()
        page.click('#map-list button[data-map-id="test-floor"]')  # bundled, no routes
        # the map shown before may still be drawn: wait for this one's read-only hint
        page.wait_for_selector("#driven-hint:has-text('read-only')")
        assert page.is_hidden("#refine")
        page.click('#map-list button[data-map-id="clash"]')
        page.wait_for_selector("#refine:not([hidden])")
        page.click("#refine")
        page.wait_for_selector("#message:not([hidden]) li")
        assert page.locator("#message li").all_inner_texts()[0].startswith(
            "routes[0]: 1 cf step along C-1")
        page.click('#map-list button[data-map-id="floor-r"]')
        page.wait_for_selector("#refine:not([hidden])")
        page.click("#refine")
        page.wait_for_function("document.getElementById('message').textContent"
                               ".startsWith('Made floor-r-fine')")
        assert page.get_attribute('#map-list button[data-map-id="floor-r-fine"]',
                                  "aria-current") == "true"
        assert page.is_hidden("#refine")  # the fine map has no routes and is fine-grained


def test_a_map_with_a_layout_refines_from_it_into_its_twin(client: TestClient) -> None:
    doc = json.loads((MAPS / "office-floor.json").read_text(encoding="utf-8"))
    assert client.post("/maps", json=doc).status_code == 201 and not doc.get("routes")
    no_routes = client.post("/maps/office-floor/refine")
    assert no_routes.status_code == 422 and "no driven routes" in no_routes.text
    r = client.post("/maps/office-floor/refine", params={"from_layout": "true",
                                                         "id": "office-floor-layout"})
    assert r.status_code == 201, r.text
    stored = client.get("/maps/office-floor-layout").json()
    want = refine_layout(NavMap.model_validate(doc)).map.model_dump(exclude_none=True)
    assert stored == {**want, "id": "office-floor-layout"}
    twin = json.loads((MAPS / "office-floor-fine.json").read_text(encoding="utf-8"))
    assert [n["id"] for n in stored["nodes"]] == [n["id"] for n in twin["nodes"]]
    # the corridor loops' landmarks give x/y, so the twin carries them where they stand
    assert stored["edges"] == NavMap.model_validate(twin).model_dump(exclude_none=True)["edges"]
    assert r.json()["warnings"] == []


def test_a_layout_without_coordinates_is_422_naming_the_node(client: TestClient) -> None:
    assert client.post("/maps", json=floor_with_routes("floor-r", ROUTES)).status_code == 201
    r = client.post("/maps/floor-r/refine", params={"from_layout": "true"})
    assert r.status_code == 422 and "has no x/y" in r.text
    assert client.get("/maps/floor-r-fine").status_code == 404  # nothing stored


@needs_chromium
def test_the_page_offers_refine_from_the_layout_on_a_map_drawn_to_scale(
        make_app: Callable[..., FastAPI]) -> None:
    doc = json.loads((MAPS / "office-floor.json").read_text(encoding="utf-8"))
    with browse(make_app()) as page:
        base = page.url.rstrip("/")
        assert page.request.post(f"{base}/maps", data=doc).status == 201
        page.reload()
        page.click('#map-list button[data-map-id="office-floor"]')
        page.wait_for_selector("#refine:not([hidden])")  # no routes, but x/y on every node
        page.click("#refine")
        page.wait_for_function("document.getElementById('message').textContent"
                               ".startsWith('Made office-floor-fine from the layout')")
        page.wait_for_selector('#drawing svg[data-granularity=fine-grained]')


def test_refine_says_which_landmarks_the_fine_map_cannot_place(client: TestClient) -> None:
    doc = floor_with_routes("floor-m", ROUTES)
    loop = next(e for e in doc["edges"] if e["behavior"] == "cf" and e["source"] == e["target"])
    loop["landmarks"] = [{"type": "vase", "side": "left"}]
    assert client.post("/maps", json=doc).status_code == 201
    r = client.post("/maps/floor-m/refine")
    assert r.status_code == 201, r.text
    assert r.json()["warnings"] == [
        "1 landmark on corridor loops (cf) left out: a loop says no position along its "
        "corridor; give them x/y and refine from the map's layout, or mark them on the edge "
        "into or out of the room they stand by"]
    assert client.get("/maps/floor-m-fine").json()["id"] == "floor-m-fine"
