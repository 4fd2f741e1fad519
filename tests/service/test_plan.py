"""POST /plan and /plan/batch: results, options and every bad-input path."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from fastapi import FastAPI
from fastapi.testclient import TestClient
from map_factory import fine_grained_doc

from service.doubles import FirstValidPlannerDouble
from service.helpers import floor, wait_ready


def plan(client: TestClient, **body: Any) -> Any:
    payload = {"map_id": "test-floor", "start": "O-1", "instruction": "go out and turn left"}
    payload.update(body)
    return client.post("/plan", json={k: v for k, v in payload.items() if v is not None})


def locations(response: Any) -> list[str]:
    return [p["location"] for p in response.json()["problems"]]


def test_plan_returns_behaviors_path_goal_and_attention(client: TestClient) -> None:
    r = plan(client)
    assert r.status_code == 200, r.text
    body = r.json()
    # The double takes the first fresh edge at each step: oor, then cf, then ior.
    assert body["behaviors"] == ["oor", "cf", "ior"]
    assert body["path"] == ["O-1", "C-1", "C-1", "O-2"]
    assert body["goal"] == "O-2"
    assert body["map_id"] == "test-floor"
    assert body["model"] == "first-valid-test-double@0"
    att = body["attention"]
    assert len(att["triplets"]) == 8 and "O-1 oor C-1" in att["triplets"]
    assert len(att["weights"]) == 4 and all(len(row) == 8 for row in att["weights"])
    assert att["weights"][0][att["triplets"].index("O-1 oor C-1")] == 1.0
    assert body["alternatives"] == [] and body["warnings"] == []


def test_attention_false_leaves_attention_out(client: TestClient) -> None:
    body = plan(client, attention=False).json()
    assert "attention" not in body and body["behaviors"] == ["oor", "cf", "ior"]


def test_beam_size_above_one_gives_alternatives(client: TestClient) -> None:
    body = plan(client, beam_size=3).json()
    alts = body["alternatives"]
    assert len(alts) == 3
    assert alts[0]["behaviors"] == body["behaviors"]
    assert [len(a["behaviors"]) for a in alts] == [3, 2, 1]


def test_inline_map_replaces_map_id(client: TestClient) -> None:
    inline = floor("inline-floor")
    r = client.post("/plan", json={"map": inline, "start": "K-1", "instruction": "go"})
    assert r.status_code == 200, r.text
    assert r.json()["map_id"] == "inline-floor" and r.json()["path"][0] == "K-1"


def test_invalid_inline_map_lists_every_problem(client: TestClient) -> None:
    inline = floor("bad-inline")
    inline["edges"].append({"source": "O-1", "behavior": "oor", "target": "C-9"})
    inline["nodes"].append({"id": "O-1", "type": "office"})
    r = client.post("/plan", json={"map": inline, "start": "O-1", "instruction": "go"})
    assert r.status_code == 422
    assert set(locations(r)) == {"body.map.nodes[5].id", "body.map.edges[8].target"}


def test_both_or_neither_map_is_422(client: TestClient) -> None:
    both = plan(client, map=floor())
    neither = client.post("/plan", json={"start": "O-1", "instruction": "go"})
    for r in (both, neither):
        assert r.status_code == 422
        assert "exactly one of map_id or map" in r.text


def test_schema_errors_list_every_field(client: TestClient) -> None:
    r = client.post("/plan", json={"map_id": "test-floor", "start": "O 1", "instruction": "",
                                   "beam_size": 0, "colour": "red"})
    assert r.status_code == 422
    assert set(locations(r)) == {"body.start", "body.instruction", "body.beam_size",
                                 "body.colour"}
    assert r.json()["error"] == "invalid_request"


def test_empty_whitespace_and_too_long_instructions_are_422(client: TestClient) -> None:
    for text, needle in (("", "at least 1"), ("  \t\n ", "only whitespace"),
                         ("a" * 2001, "at most 2000")):
        r = plan(client, instruction=text)
        assert r.status_code == 422, text
        assert locations(r) == ["body.instruction"] and needle in r.text


def test_instruction_of_2000_chars_still_plans(client: TestClient) -> None:
    assert plan(client, instruction="go " * 666 + "go").status_code == 200


def test_over_150_words_plans_with_a_warning(client: TestClient) -> None:
    r = plan(client, instruction=" ".join(["walk"] * 200))
    assert r.status_code == 200
    assert any("150 words" in w for w in r.json()["warnings"])


def test_map_over_triplet_limit_plans_with_a_warning(make_app: Callable[..., FastAPI]) -> None:
    with TestClient(make_app(FirstValidPlannerDouble(max_triplets=4))) as c:
        wait_ready(c)
        r = plan(c)
    assert r.status_code == 200
    assert len(r.json()["attention"]["triplets"]) == 4
    assert any("triplets" in w for w in r.json()["warnings"])


def test_unknown_map_is_404(client: TestClient) -> None:
    r = plan(client, map_id="no-such-floor")
    assert r.status_code == 404
    assert r.json()["error"] == "map_not_found" and "no-such-floor" in r.json()["detail"]


def test_unknown_start_is_422_naming_it(client: TestClient,
                                        double: FirstValidPlannerDouble) -> None:
    calls = double.calls
    r = plan(client, start="X-9")
    assert r.status_code == 422
    assert r.json()["error"] == "unknown_start"
    assert r.json()["problems"] == [{"location": "body.start", "severity": "error",
                                     "message": "start node 'X-9' is not in map 'test-floor'"}]
    assert double.calls == calls  # the translator never saw the request


def test_not_json_body_is_422(client: TestClient) -> None:
    r = client.post("/plan", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422 and "traceback" not in r.text.lower()


def test_batch_returns_one_result_or_error_per_item(client: TestClient) -> None:
    reqs = [{"map_id": "test-floor", "start": "O-1", "instruction": "go"},
            {"map_id": "missing", "start": "O-1", "instruction": "go"},
            {"map_id": "test-floor", "start": "Z-0", "instruction": "go"},
            {"map": floor("inline"), "start": "K-1", "instruction": "go", "attention": False}]
    r = client.post("/plan/batch", json={"requests": reqs})
    assert r.status_code == 200, r.text
    items = r.json()["results"]
    assert [i["status"] for i in items] == [200, 404, 422, 200]
    assert items[0]["result"]["goal"] == "O-2"
    assert items[1]["error"]["error"] == "map_not_found"
    assert "Z-0" in items[2]["error"]["detail"]
    assert "attention" not in items[3]["result"]


def test_batch_limits_are_1_to_64(client: TestClient) -> None:
    one = {"map_id": "test-floor", "start": "O-1", "instruction": "go"}
    assert client.post("/plan/batch", json={"requests": [one] * 64}).status_code == 200
    too_many = client.post("/plan/batch", json={"requests": [one] * 65})
    empty = client.post("/plan/batch", json={"requests": []})
    assert too_many.status_code == empty.status_code == 422
    assert locations(too_many) == ["body.requests"]


def test_batch_item_schema_errors_name_the_item(client: TestClient) -> None:
    ok = {"map_id": "test-floor", "start": "O-1", "instruction": "go"}
    r = client.post("/plan/batch", json={"requests": [ok, {**ok, "instruction": " "}]})
    assert r.status_code == 422 and locations(r) == ["body.requests[1].instruction"]


def test_batch_item_errors_are_located_in_their_item(client: TestClient) -> None:
    bad_inline = floor("bad-inline")
    bad_inline["edges"].append({"source": "O-1", "behavior": "oor", "target": "C-9"})
    reqs = [{"map_id": "test-floor", "start": "O-1", "instruction": "go"},
            {"map_id": "test-floor", "start": "O-1", "instruction": "go"},
            {"map_id": "test-floor", "start": "Z-0", "instruction": "go"},
            {"map": bad_inline, "start": "O-1", "instruction": "go"}]
    items = client.post("/plan/batch", json={"requests": reqs}).json()["results"]
    assert [i["status"] for i in items] == [200, 200, 422, 422]
    assert [p["location"] for p in items[2]["error"]["problems"]] == ["body.requests[2].start"]
    assert [p["location"] for p in items[3]["error"]["problems"]] == [
        "body.requests[3].map.edges[8].target"]


def test_a_wrong_type_map_id_gives_one_problem(client: TestClient) -> None:
    for value in (5, True, ["test-floor"], {"id": "test-floor"}):
        r = plan(client, map_id=value)
        assert r.status_code == 422, value
        assert r.json()["problems"] == [{"location": "body.map_id", "severity": "error",
                                         "message": "Input should be a valid string"}]
    r = client.post("/plan/batch", json={"requests": [
        {"map_id": "test-floor", "start": "O-1", "instruction": "go"},
        {"map_id": 3, "start": "O-1", "instruction": "go"}]})
    assert r.status_code == 422 and locations(r) == ["body.requests[1].map_id"]


def test_non_finite_coordinates_of_an_inline_map_are_422(client: TestClient) -> None:
    inline = floor("nan-inline")
    inline["nodes"][1]["x"] = float("nan")
    inline["nodes"][3]["y"] = float("inf")
    body = json.dumps({"map": inline, "start": "O-1", "instruction": "go"})  # NaN, Infinity
    r = client.post("/plan", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    assert set(locations(r)) == {"body.map.nodes[1].x", "body.map.nodes[3].y"}
    assert all("finite" in p["message"] for p in r.json()["problems"])


def test_a_plan_on_a_fine_map_names_its_places_and_may_start_in_a_corridor(
        client: TestClient) -> None:
    doc = fine_grained_doc()
    r = client.post("/plan", json={"map": doc, "start": "C-1:0:E", "instruction": "go on"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["path"][0] == "C-1:0:E" and body["places"][0] == "C-1"
    assert body["places"] == [n if ":" not in n else "C-1" for n in body["path"]]
    assert body["goal_place"] == body["places"][-1]
    r = client.post("/plan", json={"map": doc, "start": "O-1", "instruction": "go"})
    body = r.json()
    assert body["places"][0] == "O-1" and len(body["places"]) == len(body["path"])


def test_a_place_level_plan_has_its_path_as_places(client: TestClient) -> None:
    body = plan(client).json()
    assert body["places"] == body["path"] and body["goal_place"] == body["goal"]
