"""/maps: list, read, upload, replace, delete, and that bad uploads change nothing."""

from __future__ import annotations

import json
from collections.abc import Callable

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from service.helpers import floor, same_map, wait_ready


def ids(client: TestClient) -> list[str]:
    return [m["id"] for m in client.get("/maps").json()]


def test_list_shows_bundled_maps_read_only(client: TestClient) -> None:
    r = client.get("/maps")
    assert r.status_code == 200
    (summary,) = r.json()
    assert summary["id"] == "test-floor" and summary["read_only"] is True
    assert summary["nodes"] == 5 and summary["edges"] == 8
    assert summary["node_types"] == {"office": 2, "corridor": 2, "kitchen": 1}
    assert summary["granularity"] == "place-level"  # C-1 cf C-1 is a self-loop
    assert summary["landmarks"] == 1 and summary["described_routes"] == 0


def test_get_returns_the_document_with_an_etag(client: TestClient) -> None:
    r = client.get("/maps/test-floor")
    assert r.status_code == 200
    assert same_map(r.json(), floor())
    assert r.headers["etag"].strip('"') == client.get("/maps").json()[0]["etag"]


def test_upload_then_get_list_and_plan(client: TestClient) -> None:
    r = client.post("/maps", json=floor("floor-2"))
    assert r.status_code == 201, r.text
    assert r.headers["location"] == "/maps/floor-2"
    assert r.json()["id"] == "floor-2" and r.json()["read_only"] is False
    assert ids(client) == ["floor-2", "test-floor"]
    assert same_map(client.get("/maps/floor-2").json(), floor("floor-2"))
    p = client.post("/plan", json={"map_id": "floor-2", "start": "K-1", "instruction": "go"})
    assert p.status_code == 200 and p.json()["map_id"] == "floor-2"


def test_same_id_again_is_409_and_keeps_the_first(client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-2")).status_code == 201
    changed = floor("floor-2")
    changed["nodes"][0]["name"] = "changed"
    r = client.post("/maps", json=changed)
    assert r.status_code == 409 and r.json()["error"] == "map_exists"
    assert same_map(client.get("/maps/floor-2").json(), floor("floor-2"))


def test_bundled_id_is_409_on_post_and_403_on_put_and_delete(client: TestClient) -> None:
    assert client.post("/maps", json=floor("test-floor")).status_code == 409
    assert client.put("/maps/test-floor", json=floor("test-floor")).status_code == 403
    r = client.delete("/maps/test-floor")
    assert r.status_code == 403 and r.json()["error"] == "map_read_only"
    assert ids(client) == ["test-floor"]


def test_invalid_upload_is_422_with_the_complete_list(client: TestClient) -> None:
    doc = floor("broken")
    doc["nodes"].append({"id": "O-1", "type": "office"})  # duplicate node id
    doc["edges"].append({"source": "C-2", "behavior": "fly", "target": "C-1"})
    doc["edges"].append({"source": "C-2", "behavior": "cf", "target": "C-7"})  # dangling
    r = client.post("/maps", json=doc)
    assert r.status_code == 422
    body = r.json()
    assert body["error"] == "invalid_map" and body["detail"] == "invalid map: 3 problems"
    assert [(p["location"], p["message"]) for p in body["problems"]] == [
        ("edges[8].behavior", "unknown behavior 'fly' (expected one of ool, oor, iol, ior, oio, "
                              "lt, rt, cf, sp, chl, chr, chs)"),
        ("nodes[5].id", "duplicate node id 'O-1' (first at nodes[0])"),
        ("edges[9].target", "unknown node 'C-7'"),
    ]
    assert ids(client) == ["test-floor"]


def test_not_json_and_not_an_object_are_422(client: TestClient) -> None:
    r = client.post("/maps", content=b"{nope", headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["problems"][0]["location"] == "(body)"
    r = client.post("/maps", json=[1, 2])
    assert r.status_code == 422 and "JSON object" in r.text
    assert ids(client) == ["test-floor"]


@pytest.mark.parametrize(("body", "said"), [
    (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),  # past Python's recursion
    (b'{"id": 1' + b"0" * 5000 + b"}", "4300 digits"),  # past its longest int
])
def test_json_that_python_cannot_read_is_422_naming_why(client: TestClient, body: bytes,
                                                        said: str) -> None:
    for r in (client.post("/maps", content=body, headers={"content-type": "application/json"}),
              client.put("/maps/deep", content=body,
                         headers={"content-type": "application/json"})):
        assert r.status_code == 422, r.text
        problem = r.json()["problems"][0]
        assert problem["location"] == "(body)" and said in problem["message"]
    assert ids(client) == ["test-floor"]


def test_body_over_2_mb_is_413_and_changes_nothing(client: TestClient) -> None:
    doc = floor("huge")
    doc["nodes"][0]["name"] = "x" * 10
    doc["padding"] = "x" * (2 * 1024 * 1024)
    r = client.post("/maps", content=json.dumps(doc).encode(),
                    headers={"content-type": "application/json"})
    assert r.status_code == 413 and r.json()["error"] == "body_too_large"
    assert ids(client) == ["test-floor"]


def test_streamed_body_over_the_limit_is_413(client: TestClient) -> None:
    def chunks():  # no Content-Length: the limit must count what arrives
        for _ in range(3):
            yield b" " * (1024 * 1024)
    r = client.post("/maps", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413


def test_put_replaces_and_plans_use_the_new_map(client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-2")).status_code == 201
    before = client.post("/plan", json={"map_id": "floor-2", "start": "O-1",
                                        "instruction": "go"}).json()
    new = floor("floor-2")
    new["edges"][0] = {"source": "O-1", "behavior": "ool", "target": "C-2"}
    r = client.put("/maps/floor-2", json=new)
    assert r.status_code == 200 and r.json()["etag"] != client.get("/maps").json()[1]["etag"]
    assert same_map(client.get("/maps/floor-2").json(), new)
    after = client.post("/plan", json={"map_id": "floor-2", "start": "O-1",
                                       "instruction": "go"}).json()
    assert before["path"][:2] == ["O-1", "C-1"] and after["path"][:2] == ["O-1", "C-2"]


def test_put_creates_a_missing_map_with_201(client: TestClient) -> None:
    r = client.put("/maps/floor-3", json=floor("floor-3"))
    assert r.status_code == 201 and r.headers["location"] == "/maps/floor-3"


def test_put_with_another_id_in_the_body_is_422(client: TestClient) -> None:
    r = client.put("/maps/floor-3", json=floor("floor-4"))
    assert r.status_code == 422
    assert r.json()["problems"][0]["location"] == "id" and "floor-4" in r.text
    assert ids(client) == ["test-floor"]


def test_invalid_put_leaves_the_old_map(client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-2")).status_code == 201
    bad = floor("floor-2")
    bad["edges"][0]["target"] = "nowhere"
    assert client.put("/maps/floor-2", json=bad).status_code == 422
    assert same_map(client.get("/maps/floor-2").json(), floor("floor-2"))


def test_non_finite_coordinates_are_422_and_store_nothing(client: TestClient) -> None:
    doc = json.dumps(floor("floor-nan")).replace('"x": 2.0', '"x": NaN', 1)
    doc = doc.replace('"y": 2.0', '"y": 1e999', 1)  # JSON text: 1e999 reads as infinity
    r = client.post("/maps", content=doc, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    assert {(p["location"], p["message"]) for p in r.json()["problems"]} == {
        ("nodes[1].x", "Input should be a finite number"),
        ("nodes[4].y", "Input should be a finite number")}
    assert ids(client) == ["test-floor"]
    assert client.post("/maps", json=floor("floor-2")).status_code == 201
    r = client.put("/maps/floor-2", content=doc.replace("floor-nan", "floor-2"),
                   headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert same_map(client.get("/maps/floor-2").json(), floor("floor-2"))


def test_delete_then_404(client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-2")).status_code == 201
    assert client.delete("/maps/floor-2").status_code == 204
    assert client.get("/maps/floor-2").status_code == 404
    assert client.delete("/maps/floor-2").status_code == 404
    p = client.post("/plan", json={"map_id": "floor-2", "start": "O-1", "instruction": "go"})
    assert p.status_code == 404


def test_unknown_map_is_404_and_bad_id_is_422(client: TestClient) -> None:
    r = client.get("/maps/nope")
    assert r.status_code == 404 and r.json() == {
        "error": "map_not_found", "detail": "no map with id 'nope'", "problems": []}
    r = client.get("/maps/a%20b")  # a space is not allowed in an id
    assert r.status_code == 422 and r.json()["problems"][0]["location"] == "path.map_id"


def test_ids_that_look_like_sql_or_paths_are_just_ids(client: TestClient) -> None:
    for weird in ("x'--", "%2E%2E", "a;b", "%2E%2E%2Fetc"):
        r = client.get(f"/maps/{weird}")
        assert r.status_code in (404, 422), weird
    doc = floor("drop.table@maps#1")
    assert client.post("/maps", json=doc).status_code == 201
    assert client.get("/maps/drop.table@maps%231").json()["id"] == "drop.table@maps#1"
    assert ids(client) == ["drop.table@maps#1", "test-floor"]


def test_bundled_maps_are_never_written_to_the_database(
        make_app: Callable[..., FastAPI], tmp_path) -> None:
    with TestClient(make_app()) as c:
        wait_ready(c)
        c.post("/maps", json=floor("floor-2"))
    import sqlite3
    rows = sqlite3.connect(tmp_path / "db.sqlite3").execute("SELECT id FROM maps").fetchall()
    assert rows == [("floor-2",)]


def test_render_svg_draws_nodes_and_the_route(client: TestClient) -> None:
    r = client.get("/maps/test-floor/render.svg")
    assert r.status_code == 200 and r.headers["content-type"].startswith("image/svg+xml")
    assert r.text.lstrip().startswith("<svg") and 'data-node-id="K-1"' in r.text
    assert 'class="route' not in r.text
    r = client.get("/maps/test-floor/render.svg", params={"start": "O-1", "plan": "oor lt iol"})
    assert r.status_code == 200 and 'class="route' in r.text
    assert 'data-start="O-1"' in r.text and 'data-goal="K-1"' in r.text
    same = client.get("/maps/test-floor/render.svg", params={"start": "O-1",
                                                             "plan": "oor,lt,iol"})
    assert same.text == r.text


def test_render_errors_are_404_and_422(client: TestClient) -> None:
    assert client.get("/maps/nope/render.svg").status_code == 404
    r = client.get("/maps/test-floor/render.svg", params={"start": "X-1"})
    assert r.status_code == 422 and r.json()["problems"][0]["location"] == "query.start"
    assert "X-1" in r.json()["detail"]
    r = client.get("/maps/test-floor/render.svg", params={"start": "O-1", "plan": "oor rt"})
    assert r.status_code == 422 and r.json()["problems"][0]["location"] == "query.plan"
    assert "'rt' is not possible at C-1" in r.json()["detail"]
    r = client.get("/maps/test-floor/render.svg", params={"plan": "oor"})
    assert r.status_code == 422 and "start" in r.json()["detail"]


def test_render_draws_the_exact_node_path_when_given(client: TestClient) -> None:
    # From C-1, "cf" then "lt": the path is C-1 C-1 C-2; a path that skips the loop is refused.
    ok = client.get("/maps/test-floor/render.svg",
                    params={"start": "O-1", "plan": "oor cf lt", "path": "O-1 C-1 C-1 C-2"})
    assert ok.status_code == 200 and 'data-goal="C-2"' in ok.text
    bad = client.get("/maps/test-floor/render.svg",
                     params={"start": "O-1", "plan": "oor cf lt", "path": "O-1 C-1 C-2 C-2"})
    assert bad.status_code == 422 and bad.json()["problems"][0]["location"] == "query.plan"
    short = client.get("/maps/test-floor/render.svg",
                       params={"start": "O-1", "plan": "oor cf", "path": "O-1 C-1"})
    assert short.status_code == 422 and "3 nodes for 2 behaviors, got 2" in short.json()["detail"]
    assert short.json()["problems"][0]["location"] == "query.path"
    elsewhere = client.get("/maps/test-floor/render.svg",
                           params={"start": "O-1", "plan": "oor cf", "path": "C-1 C-1 C-1"})
    assert elsewhere.status_code == 422
    assert elsewhere.json()["problems"] == [{"location": "query.path", "severity": "error",
                                             "message": "step 0: path must begin at the start "
                                                        "'O-1', not 'C-1'"}]


def test_routes_are_added_to_an_uploaded_map_and_bad_ones_change_nothing(
        client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-2")).status_code == 201
    first = {"plan": "O-1 oor C-1 cf C-1 cf C-1 ior O-2"}
    r = client.post("/maps/floor-2/routes", json={"routes": [first]})
    assert r.status_code == 200, r.text
    assert r.json()["routes"] == 1
    etag = r.json()["etag"]
    second = {"plan": "O-1 oor C-1 lt C-2 iol K-1"}
    r = client.post("/maps/floor-2/routes", json={"routes": [second]})
    assert r.json()["routes"] == 2 and r.json()["etag"] != etag
    assert client.get("/maps/floor-2").json()["routes"] == [first, second]
    bad = client.post("/maps/floor-2/routes", json={"routes": [
        second, {"plan": "O-1 oor C-1 iol K-1"}]})
    assert bad.status_code == 422
    assert bad.json()["problems"] == [{"location": "routes[1].plan", "severity": "error",
                                       "message": "step 2 (C-1 iol K-1) is not an edge of "
                                                  "the map"}]
    assert client.get("/maps/floor-2").json()["routes"] == [first, second]  # unchanged
    assert client.post("/maps/floor-2/routes", json={"routes": []}).status_code == 422
    assert client.post("/maps/nosuch/routes", json={"routes": [first]}).status_code == 404
    assert client.post("/maps/test-floor/routes", json={"routes": [first]}).status_code == 403


def test_concurrent_route_additions_are_never_lost(client: TestClient) -> None:
    from concurrent.futures import ThreadPoolExecutor

    assert client.post("/maps", json=floor("floor-3")).status_code == 201
    plans = [f"O-1 oor C-1{' cf C-1' * k} ior O-2" for k in range(8)]

    def add(plan: str) -> int:
        return client.post("/maps/floor-3/routes", json={"routes": [{"plan": plan}]}).status_code

    with ThreadPoolExecutor(8) as pool:
        codes = list(pool.map(add, plans))
    stored = [r["plan"] for r in client.get("/maps/floor-3").json()["routes"]]
    assert codes.count(200) == len(stored) and sorted(stored) == sorted(
        p for p, c in zip(plans, codes, strict=True) if c == 200)
    assert all(c in (200, 409) for c in codes) and codes.count(200) >= 1


def test_routes_are_removed_by_position_or_all_at_once(client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-4")).status_code == 201
    bare = client.get("/maps/floor-4").headers["ETag"]
    plans = [{"plan": f"O-1 oor C-1{' cf C-1' * k} ior O-2"} for k in range(4)]
    assert client.post("/maps/floor-4/routes", json={"routes": plans}).json()["routes"] == 4
    r = client.delete("/maps/floor-4/routes", params={"index": [2, 0]})
    assert r.status_code == 200, r.text
    assert r.json()["routes"] == 2
    assert client.get("/maps/floor-4").json()["routes"] == [plans[1], plans[3]]
    r = client.delete("/maps/floor-4/routes")
    assert r.status_code == 200 and r.json()["routes"] == 0
    after = client.get("/maps/floor-4")
    assert "routes" not in after.json() and after.headers["ETag"] == bare  # the bare map again


def test_bad_route_positions_are_422_and_change_nothing(client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-5")).status_code == 201
    plan = {"plan": "O-1 oor C-1 ior O-2"}
    assert client.post("/maps/floor-5/routes", json={"routes": [plan]}).status_code == 200
    r = client.delete("/maps/floor-5/routes", params={"index": [0, 3]})
    assert r.status_code == 422
    assert r.json()["problems"] == [{"location": "query.index", "severity": "error",
                                     "message": "no route 3: map 'floor-5' has 1 route "
                                                "(0 to 0)"}]
    negative = client.delete("/maps/floor-5/routes", params={"index": [-1, 0]})
    assert negative.status_code == 422
    assert [p["message"] for p in negative.json()["problems"]] == [
        "-1 is not a route position (0 or more)"]
    assert client.delete("/maps/floor-5/routes", params={"index": "x"}).status_code == 422
    assert client.get("/maps/floor-5").json()["routes"] == [plan]
    assert client.delete("/maps/test-floor/routes").status_code == 403
    assert client.delete("/maps/nosuch/routes").status_code == 404


def test_route_edits_with_if_match_apply_to_that_version_only(client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-6")).status_code == 201
    first, second = {"plan": "O-1 oor C-1 ior O-2"}, {"plan": "O-1 oor C-1 cf C-1 ior O-2"}
    etag = client.get("/maps/floor-6").headers["ETag"]  # quoted, as HTTP writes it
    r = client.post("/maps/floor-6/routes", json={"routes": [first]},
                    headers={"If-Match": etag})
    assert r.status_code == 200, r.text
    stale = client.post("/maps/floor-6/routes", json={"routes": [second]},
                        headers={"If-Match": etag})
    assert stale.status_code == 412 and stale.json()["error"] == "map_changed"
    assert r.json()["etag"] in stale.json()["detail"]
    gone = client.delete("/maps/floor-6/routes", params={"index": 0},
                         headers={"If-Match": etag})
    assert gone.status_code == 412
    assert client.get("/maps/floor-6").json()["routes"] == [first]  # unchanged
    current = client.get("/maps/floor-6").headers["ETag"]
    now = client.delete("/maps/floor-6/routes", params={"index": 0},
                        headers={"If-Match": f'"zzz", {current}'})
    assert now.status_code == 200 and now.json()["routes"] == 0  # one of a list is enough


def test_described_routes_keep_their_words_and_overlong_words_change_nothing(
        client: TestClient) -> None:
    assert client.post("/maps", json=floor("floor-9")).status_code == 201
    described = {"plan": "O-1 oor C-1 lt C-2 iol K-1",
                 "instruction": "go out right, turn left at the end. the door past the sofa"}
    r = client.post("/maps/floor-9/routes", json={"routes": [described]})
    assert r.status_code == 200, r.text
    assert (r.json()["routes"], r.json()["described_routes"]) == (1, 1)
    assert client.get("/maps/floor-9").json()["routes"] == [described]
    long = {**described, "instruction": "x" * 2001}
    bad = client.post("/maps/floor-9/routes", json={"routes": [long]})
    assert bad.status_code == 422
    assert "instruction" in bad.text and "2000" in bad.text
    assert client.get("/maps/floor-9").json()["routes"] == [described]  # unchanged
