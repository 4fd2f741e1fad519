"""The validator: every rule of the map format, each problem with its location."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from map_factory import edge, fine_grained_doc, place_level_doc

from app.maps.schema import MAX_EDGES, MAX_NODES
from app.maps.validate import MapInvalid, load_map, summarize, validate_map


def problems(doc: Any) -> list[str]:
    return [str(p) for p in validate_map(doc).errors]


def test_valid_place_level_map_passes() -> None:
    report = validate_map(place_level_doc())
    assert report.ok and report.errors == []
    assert report.map is not None and report.map.id == "two-halls"
    assert report.granularity == "place-level"


def test_a_place_level_map_that_cannot_say_its_corridor_counts_is_warned() -> None:
    """No x/y on every node and no driven routes: the warning says what would give the
    counts; either of them, or no corridor loop, leaves it out."""
    doc = place_level_doc()
    [warning] = validate_map(doc).warnings
    assert warning.location == "(map)" and warning.message.startswith(
        "a place-level map with 2 corridor loops, no x/y on 7 of its 7 nodes and no driven "
        "routes: nothing in it says how many corridor steps lie between two doors")
    assert "give every node x and y" in warning.message and "driven routes" in warning.message
    routed = {**doc, "routes": [{"plan": "O-1 oor C-1 cf C-1 ior O-2"}]}
    assert validate_map(routed).warnings == []
    drawn = {**doc, "nodes": [{**n, "x": float(i), "y": 0.0} for i, n in enumerate(doc["nodes"])]}
    assert "(map)" not in [w.location for w in validate_map(drawn).warnings]
    half = {**doc, "nodes": [{**n, "x": 1.0, "y": 1.0} if i % 2 else n
                             for i, n in enumerate(doc["nodes"])]}
    assert "no x/y on 4 of its 7 nodes" in validate_map(half).warnings[0].message
    loopless = {**doc, "edges": [e for e in doc["edges"] if e["behavior"] != "cf"]}
    assert validate_map(loopless).warnings == []


def test_valid_fine_grained_map_passes() -> None:
    report = validate_map(fine_grained_doc())
    assert report.ok
    assert report.granularity == "fine-grained"


def test_a_map_must_be_an_object() -> None:
    assert problems([1, 2]) == ["(map): a map must be a JSON object"]


def test_missing_fields_are_located() -> None:
    doc = place_level_doc()
    del doc["nodes"][2]["type"]
    del doc["edges"][4]["target"]
    found = problems(doc)
    assert "nodes[2].type: Field required" in found
    assert "edges[4].target: Field required" in found


def test_unknown_behavior_is_named_with_the_vocabulary() -> None:
    doc = place_level_doc()
    doc["edges"][3]["behavior"] = "jump"
    (msg,) = problems(doc)
    assert msg.startswith("edges[3].behavior: unknown behavior 'jump'")
    assert "ool, oor, iol, ior, oio, lt, rt, cf, sp, chl, chr, chs" in msg


def test_unknown_node_type() -> None:
    doc = place_level_doc()
    doc["nodes"][0]["type"] = "garage"
    (msg,) = problems(doc)
    assert msg.startswith("nodes[0].type: unknown value 'garage'")
    assert "corridor" in msg and "bathroom" in msg


@pytest.mark.parametrize(("field", "value", "where"), [
    ("type", "plant", "edges[2].landmarks[0].type: unknown value 'plant'"),
    ("side", "up", "edges[2].landmarks[0].side: unknown value 'up'"),
    ("count", 0, "edges[2].landmarks[0].count: Input should be greater than or equal to 1"),
])
def test_bad_landmarks(field: str, value: Any, where: str) -> None:
    doc = place_level_doc()
    doc["edges"][2]["landmarks"][0][field] = value
    (msg,) = problems(doc)
    assert msg.startswith(where)


def test_landmark_with_count_is_valid() -> None:
    doc = place_level_doc()
    doc["edges"][2]["landmarks"] = [{"type": "lamp", "side": "right", "count": 2}]
    assert validate_map(doc).ok


def test_extra_fields_are_rejected() -> None:
    doc = place_level_doc()
    doc["nodes"][1]["colour"] = "red"
    assert problems(doc) == ["nodes[1].colour: Extra inputs are not permitted"]


@pytest.mark.parametrize("bad_id", ["", "O 1", "O/1", "x" * 65, "é-1"])
def test_id_pattern(bad_id: str) -> None:
    doc = place_level_doc()
    doc["nodes"].append({"id": bad_id, "type": "room"})
    found = problems(doc)
    assert found == [f"nodes[7].id: invalid id {bad_id!r}: 1-64 letters, digits or _.:@#-"]


def test_a_landmark_gives_x_and_y_together_or_neither() -> None:
    doc = place_level_doc()
    loop = next(e for e in doc["edges"] if e["behavior"] == "cf")
    loop["landmarks"] = [{"type": "vase", "side": "left", "x": 4}]
    found = problems(doc)
    assert len(found) == 1 and found[0].endswith(
        "give the landmark's x and y together, or neither: it has only x")


@pytest.mark.parametrize("dots", [".", "..", "..."])
def test_a_map_id_of_dots_alone_is_refused(dots: str) -> None:
    """No URL can name it: a client reads /maps/.. as /maps/, so it could not be read or
    deleted once stored. A node's id of dots is no such problem (it is never a path)."""
    doc = place_level_doc()
    doc["id"] = dots
    assert problems(doc) == [f"id: a map id of dots alone ({dots!r}) cannot be named in a URL"]
    doc["id"] = "a.b"
    doc["nodes"].append({"id": dots, "type": "room"})
    assert problems(doc) == []


@pytest.mark.parametrize("good_id", ["a", "C-0:2:E", "x_y.z@1#2", "x" * 64])
def test_id_pattern_accepts(good_id: str) -> None:
    doc = place_level_doc()
    doc["nodes"].append({"id": good_id, "type": "room"})
    assert validate_map(doc).ok


def test_duplicate_node_id() -> None:
    doc = place_level_doc()
    doc["nodes"].append({"id": "O-2", "type": "room"})
    assert problems(doc) == ["nodes[7].id: duplicate node id 'O-2' (first at nodes[1])"]


def test_dangling_edges_name_the_missing_node() -> None:
    doc = place_level_doc()
    doc["edges"].append(edge("C-9", "cf", "C-9"))
    doc["edges"].append(edge("C-1", "iol", "O-77"))
    assert problems(doc) == [
        "edges[15].source: unknown node 'C-9'",
        "edges[15].target: unknown node 'C-9'",
        "edges[16].target: unknown node 'O-77'",
    ]


def test_duplicate_edge() -> None:
    doc = place_level_doc()
    doc["edges"].append(edge("C-1", "lt", "C-2"))
    assert problems(doc) == ["edges[15]: duplicate edge C-1 lt C-2 (first at edges[8])"]


@pytest.mark.parametrize(("src", "beh", "dst", "expected"), [
    ("C-1", "oor", "C-2", "edges[15].source: 'oor' needs a source of type "
                          "bathroom/kitchen/lab/office/room, but 'C-1' is a corridor"),
    ("O-1", "ool", "O-2", "edges[15].target: 'ool' needs a target of type corridor/hall, "
                          "but 'O-2' is a office"),
    ("C-1", "iol", "C-2", "edges[15].target: 'iol' needs a target of type "
                          "bathroom/kitchen/lab/office/room, but 'C-2' is a corridor"),
    ("O-1", "oio", "C-2", "edges[15].target: 'oio' needs a target of type "
                          "bathroom/kitchen/lab/office/room, but 'C-2' is a corridor"),
    ("O-1", "lt", "C-2", "edges[15].source: 'lt' needs a source of type corridor/hall, "
                         "but 'O-1' is a office"),
    ("C-1", "chs", "R-1", "edges[15].target: 'chs' needs a target of type corridor/hall, "
                          "but 'R-1' is a room"),
])
def test_behavior_type_rules(src: str, beh: str, dst: str, expected: str) -> None:
    doc = place_level_doc()
    doc["edges"].append(edge(src, beh, dst))
    assert problems(doc) == [expected]


def test_hall_behaviors_allowed_from_hall_nodes() -> None:
    doc = place_level_doc()
    doc["nodes"].append({"id": "H-1", "type": "hall"})
    doc["edges"] += [edge("C-1", "cf", "H-1"), edge("H-1", "chl", "C-2"),
                     edge("H-1", "iol", "R-1")]
    assert validate_map(doc).ok


def test_every_problem_is_reported_at_once() -> None:
    doc = place_level_doc()
    doc["nodes"].append({"id": "O-1", "type": "office"})
    doc["nodes"][3]["type"] = "cave"
    doc["edges"][0]["behavior"] = "fly"
    doc["edges"][5]["target"] = "nowhere"
    doc["edges"].append(edge("C-1", "ool", "C-2"))
    found = problems(doc)
    assert len(found) == 5
    assert {f.split(":")[0] for f in found} == {
        "nodes[7].id", "nodes[3].type", "edges[0].behavior", "edges[5].target",
        "edges[15].source"}


def test_node_limit() -> None:
    doc = {"id": "big", "nodes": [{"id": f"R-{i}", "type": "room"} for i in range(MAX_NODES + 1)],
           "edges": []}
    found = problems(doc)
    assert "nodes: 5001 nodes, more than the 5000 allowed" in found
    doc["nodes"].pop()
    assert validate_map(doc).ok


def test_edge_limit() -> None:
    nodes = [{"id": f"C-{i}", "type": "corridor"} for i in range(200)]
    edges = [edge(f"C-{i}", b, f"C-{j}") for i in range(200) for j in range(0, 200, 2)
             for b in ("lt",)]
    assert len(edges) == MAX_EDGES
    doc = {"id": "dense", "nodes": nodes, "edges": edges}
    assert validate_map(doc).ok
    doc["edges"].append(edge("C-0", "rt", "C-1"))
    assert "edges: 20001 edges, more than the 20000 allowed" in problems(doc)


def test_granularity_place_level_by_branching_without_self_loops() -> None:
    doc = place_level_doc()
    doc["edges"] = [e for e in doc["edges"] if e["source"] != e["target"]]
    report = validate_map(doc)
    assert report.ok and report.granularity == "place-level"


def test_granularity_fine_grained_without_place_fields() -> None:
    doc = {"id": "chain", "nodes": [{"id": "O-1", "type": "office"},
                                    {"id": "C-1", "type": "corridor"}],
           "edges": [edge("O-1", "oor", "C-1")]}
    report = validate_map(doc)
    assert report.ok and report.granularity == "fine-grained"


def test_fine_grained_branching_is_an_error() -> None:
    doc = fine_grained_doc()
    doc["nodes"].append({"id": "C-1:3:E", "type": "corridor", "place": "C-1"})
    doc["edges"].append(edge("C-1:0:E", "cf", "C-1:3:E"))
    report = validate_map(doc)
    assert not report.ok and report.map is None
    assert [str(p) for p in report.errors] == [
        "edges[5]: fine-grained map (nodes name their place) but C-1:0:E cf already leads "
        "elsewhere (edges[1])"]


def test_load_map_reads_files_and_raises_with_every_problem(tmp_path: Path) -> None:
    good = tmp_path / "good.json"
    good.write_text(json.dumps(place_level_doc()))
    assert load_map(good).id == "two-halls"
    doc = copy.deepcopy(place_level_doc())
    doc["edges"][0]["target"] = "X-1"
    doc["edges"][1]["behavior"] = "zz"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(MapInvalid) as err:
        load_map(bad)
    assert [p.location for p in err.value.problems] == ["edges[1].behavior", "edges[0].target"]
    assert "unknown node 'X-1'" in str(err.value)


def test_load_map_file_errors(tmp_path: Path) -> None:
    with pytest.raises(MapInvalid, match="cannot read"):
        load_map(tmp_path / "missing.json")
    broken = tmp_path / "broken.json"
    broken.write_text("{nope")
    with pytest.raises(MapInvalid, match="not JSON"):
        load_map(broken)


def test_summarize_counts() -> None:
    s = summarize(load_map(place_level_doc()))
    assert s["nodes"] == 7 and s["edges"] == 15
    assert s["node_types"]["corridor"] == 2 and s["behaviors"]["iol"] == 3
    doc = place_level_doc()
    assert s["landmarks"] == sum(len(e.get("landmarks", [])) for e in doc["edges"]) == 2
    doc["edges"][0]["landmarks"] = [*doc["edges"][0].get("landmarks", []),
                                    {"type": "lamp", "side": "right", "count": 2}]
    assert summarize(load_map(doc))["landmarks"] == 3


# --- driven routes ----------------------------------------------------------------


def test_driven_routes_that_run_on_the_map_are_kept_and_counted() -> None:
    doc = place_level_doc()
    doc["routes"] = [{"plan": "O-1 oor C-1 cf C-1 cf C-1 iol O-3"}, {"plan": "O-1"}]
    navmap = load_map(doc)
    assert [r.plan for r in navmap.routes or []] == [r["plan"] for r in doc["routes"]]
    assert summarize(navmap)["routes"] == 2 and summarize(navmap)["described_routes"] == 0
    doc["routes"][0]["instruction"] = "go right, on past the vase. the door on the left"
    assert summarize(load_map(doc))["described_routes"] == 1
    assert summarize(load_map(place_level_doc()))["routes"] == 0
    assert "routes" not in load_map(place_level_doc()).model_dump(exclude_none=True)


@pytest.mark.parametrize(("route", "where", "message"), [
    ({"plan": "O-1 oor C-1 cf C-9"}, "routes[1].plan",
     "step 2 (C-1 cf C-9) is not an edge of the map"),
    ({"plan": "O-1 oor C-1 iol"}, "routes[1].plan", "it has 4 words, not an odd number"),
    ({"plan": "Q-7 oor C-1"}, "routes[1].plan", "the start 'Q-7' is not a node of the map"),
    ({"plan": "O-1 ior C-1"}, "routes[1].plan", "step 1 (O-1 ior C-1) is not an edge"),
    ({"plan": "   "}, "routes[1].plan", "the plan is only whitespace"),
    ({"plan": ""}, "routes[1].plan", "at least 1 character"),
    ({"route": "O-1"}, "routes[1].plan", "Field required"),
])
def test_a_driven_route_that_cannot_run_is_an_error_at_its_location(
        route: dict[str, Any], where: str, message: str) -> None:
    doc = place_level_doc()
    doc["routes"] = [{"plan": "O-1 oor C-1"}, route]
    report = validate_map(doc)
    assert not report.ok
    assert any(p.location == where and message in p.message for p in report.errors), \
        [str(p) for p in report.errors]


def test_driven_routes_that_disagree_on_a_count_are_a_warning_naming_both() -> None:
    doc = place_level_doc()
    doc["routes"] = [{"plan": "O-1 oor C-1 cf C-1 iol O-3"},
                     {"plan": "O-1 oor C-1 cf C-1 iol O-3"},  # agrees
                     {"plan": "O-1 oor C-1 cf C-1 cf C-1 iol O-3"},
                     {"plan": "O-1 oor C-1 iol O-3"}]  # the same pair again: one warning
    report = validate_map(doc)
    assert report.ok
    assert [str(w) for w in report.warnings] == [
        "routes[2].plan: 2 cf steps between O-1 oor C-1 and C-1 iol O-3, but routes[0] has 1; "
        "that count is left unknown"]
