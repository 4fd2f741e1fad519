"""The maps shipped in ``maps/``: dataset style, drawable, and known plans on each."""

from __future__ import annotations

import json
import re
from collections import Counter
from pathlib import Path

import pytest

from app.data.dataset import DEFAULT_DATA_DIR, parse_answer
from app.graph.behavioral import BehavioralGraph, PlanError
from app.graph.trace import count_paths, trace_behaviors
from app.maps.notation import PREFIX_TYPES, format_triplets, map_from_triplets
from app.maps.schema import NavMap
from app.maps.validate import load_map, validate_map
from app.refine.orient import refine_layout

MAPS_DIR = Path(__file__).resolve().parents[1] / "maps"
NAMES = ("office-floor", "lab-wing", "two-corridors")
CORRIDOR_MOVES = {"lt", "rt", "sp", "chl", "chr", "chs", "cf"}

# (map, gold plan in the dataset's answer notation)
KNOWN_PLANS = [
    ("office-floor", "O-0 ool C-0 cf C-0 iol O-3"),
    ("office-floor", "K-0 oor C-0 lt C-1 ior O-8"),
    ("office-floor", "O-9 ool C-1 rt C-0 cf C-0 iol B-0"),
    ("lab-wing", "O-1 ool C-0 chs C-1 iol L-2"),
    ("lab-wing", "L-3 ool C-1 chr C-2 cf C-2 ior R-2"),
    ("lab-wing", "K-0 oor C-2 chr C-0 iol O-2"),
    ("lab-wing", "L-0 oio L-1"),
    ("two-corridors", "O-1 ool C-0 lt C-2 cf C-2 ior O-5"),
    ("two-corridors", "B-1 ool C-1 rt C-2 rt C-3 iol O-7"),
    ("two-corridors", "O-0 ool C-0 sp C-1 cf C-1 iol O-3"),
]
# (map, start, behaviors, index of the first impossible step)
IMPOSSIBLE = [
    ("office-floor", "K-0", "oor rt ior", 1),
    ("lab-wing", "O-1", "ool lt", 1),
    ("two-corridors", "R-0", "oor cf rt", 2),
    ("two-corridors", "O-5", "ior", 0),
]


def bundled(name: str) -> NavMap:
    return load_map(MAPS_DIR / f"{name}.json")


def test_the_three_maps_are_there() -> None:
    assert {p.stem for p in MAPS_DIR.glob("*.json")} >= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_map_is_valid_place_level_with_ids_equal_to_file_names(name: str) -> None:
    report = validate_map(json.loads((MAPS_DIR / f"{name}.json").read_text()))
    assert report.ok and report.problems == [] and report.granularity == "place-level"
    assert report.map is not None and report.map.id == name


@pytest.mark.parametrize("name", NAMES)
def test_map_is_in_the_dataset_style(name: str) -> None:
    m = bundled(name)
    types = {n.id: n.type for n in m.nodes}
    for node in m.nodes:
        assert re.fullmatch(r"[ORCKBL]-\d+", node.id), node.id
        assert PREFIX_TYPES[node.id[0]] == node.type
        assert node.x is not None and node.y is not None
        if node.type in ("office", "room", "lab"):
            assert node.name == f"{node.type}-{node.id[2:]}"
        else:
            assert node.name is None
    corridors = [n for n, t in types.items() if t == "corridor"]
    loops = {e.source for e in m.edges if e.source == e.target}
    assert loops == set(corridors)  # one cf self-loop per corridor, nothing else loops
    for e in m.edges:
        if types[e.source] == "corridor" and types[e.target] == "corridor":
            assert e.behavior in CORRIDOR_MOVES
    for room in (n for n, t in types.items() if t != "corridor"):
        exits = {(e.behavior, e.target) for e in m.edges if e.source == room}
        entries = {(e.behavior, e.source) for e in m.edges if e.target == room}
        corridor_exits = {t for b, t in exits if b in ("ool", "oor")}
        corridor_entries = {s for b, s in entries if b in ("iol", "ior")}
        assert len(corridor_exits) == 1 and corridor_exits == corridor_entries, room


@pytest.mark.parametrize("name", NAMES)
def test_map_has_landmarks_and_round_trips_through_the_notation(name: str) -> None:
    m = bundled(name)
    landmarks = [lm for e in m.edges for lm in e.landmarks]
    assert len(landmarks) >= 5
    back = map_from_triplets(m.id, format_triplets(m))
    assert format_triplets(back) == format_triplets(m)
    assert {(n.id, n.type, n.name) for n in back.nodes} == \
        {(n.id, n.type, n.name) for n in m.nodes}


def test_office_floor_is_offices_along_a_corridor_with_vases_and_a_kitchen() -> None:
    m = bundled("office-floor")
    types = Counter(n.type for n in m.nodes)
    assert types["kitchen"] >= 1 and types["office"] >= 8
    along_c0 = {e.source for e in m.edges if e.target == "C-0" and e.source.startswith("O-")}
    assert len(along_c0) >= 6
    vases = [lm for e in m.edges for lm in e.landmarks if lm.type == "vase"]
    assert len(vases) >= 3


def test_lab_wing_crosses_a_hall_and_two_corridors_has_intersections() -> None:
    lab = Counter(e.behavior for e in bundled("lab-wing").edges)
    assert lab["chs"] >= 2 and lab["chl"] >= 2 and lab["chr"] >= 2 and lab["oio"] >= 2
    assert sum(n.type == "lab" for n in bundled("lab-wing").nodes) >= 4
    two = bundled("two-corridors")
    behaviors = Counter(e.behavior for e in two.edges)
    assert behaviors["sp"] >= 2 and behaviors["lt"] >= 3 and behaviors["rt"] >= 3
    assert sum(n.type == "bathroom" for n in two.nodes) >= 3


@pytest.mark.parametrize(("name", "answer"), KNOWN_PLANS)
def test_known_plans_execute(name: str, answer: str) -> None:
    g = BehavioralGraph(bundled(name))
    start, plan = parse_answer(answer)
    path = g.execute(start, plan)
    assert path == [start, *(s.target for s in plan)]
    behaviors = [s.behavior for s in plan]
    assert path in g.paths(start, behaviors)  # the behaviors alone allow it too


@pytest.mark.parametrize(("name", "start", "plan", "index"), IMPOSSIBLE)
def test_impossible_plans_fail_at_the_right_step(name: str, start: str, plan: str,
                                                 index: int) -> None:
    g = BehavioralGraph(bundled(name))
    with pytest.raises(PlanError) as err:
        trace_behaviors(g, start, plan.split())
    assert err.value.index == index
    assert g.paths(start, plan.split()) == []


def test_behaviors_alone_branch_on_these_place_level_maps() -> None:
    g = BehavioralGraph(bundled("two-corridors"))
    behaviors = ["ool", "rt", "rt", "iol"]
    paths = g.paths("B-1", behaviors)
    assert ["B-1", "C-1", "C-2", "C-3", "O-7"] in paths
    assert {p[3] for p in paths} == {"C-0", "C-3"}  # C-2 rt leads to both
    assert count_paths(g, "B-1", behaviors) == len(paths) > 1


@pytest.mark.skipif(not (DEFAULT_DATA_DIR / "maps").exists(),
                    reason=f"dataset maps not found at {DEFAULT_DATA_DIR}")
def test_no_bundled_map_is_a_copy_of_a_dataset_map() -> None:
    ours = {name: set(format_triplets(bundled(name)).split(" ; ")) for name in NAMES}
    for path in (DEFAULT_DATA_DIR / "maps").glob("*.json"):
        theirs = set(format_triplets(load_map(path)).split(" ; "))
        for name, mine in ours.items():
            plain = {re.sub(r"\[[^\]]*\]", "", t) for t in mine}
            assert len(plain & theirs) < 0.6 * len(plain), (name, path.stem)


# The fine-grained versions: corridor positions (maps-fine conventions), x/y and landmarks.
FINE = {"office-floor-fine": "office-floor", "two-corridors-fine": "two-corridors",
        "lab-wing-fine": "lab-wing"}
POSITION = re.compile(r"(C-\d+)@(\d+):([NESW])")
# (fine map, start, behaviors, the place-level plan they make once projected onto places)
FINE_PLANS = [
    ("office-floor-fine", "O-0", "ool cf cf cf cf cf iol",
     "O-0 ool C-0" + " cf C-0" * 5 + " iol O-3"),
    ("office-floor-fine", "K-0", "oor cf cf cf cf cf cf cf cf lt cf cf cf cf ior",
     "K-0 oor C-0" + " cf C-0" * 8 + " lt C-1" + " cf C-1" * 4 + " ior R-1"),
    ("office-floor-fine", "O-9", "ool cf cf cf rt cf cf cf cf iol",
     "O-9 ool C-1" + " cf C-1" * 3 + " rt C-0" + " cf C-0" * 4 + " iol B-0"),
    ("two-corridors-fine", "O-1", "ool cf cf cf sp cf cf ior",
     "O-1 ool C-0 cf C-0 cf C-0 cf C-0 sp C-1 cf C-1 cf C-1 ior R-1"),
    ("two-corridors-fine", "B-1", "ool cf rt cf cf cf cf cf rt cf cf ior",
     "B-1 ool C-1 cf C-1 rt C-2" + " cf C-2" * 5 + " rt C-3 cf C-3 cf C-3 ior B-3"),
    ("lab-wing-fine", "O-1", "ool cf cf cf chs cf cf iol",
     "O-1 ool C-0" + " cf C-0" * 3 + " chs C-1 cf C-1 cf C-1 iol L-2"),
]


@pytest.mark.parametrize("name", FINE)
def test_fine_map_is_valid_fine_grained_and_never_branches(name: str) -> None:
    report = validate_map(json.loads((MAPS_DIR / f"{name}.json").read_text()))
    assert report.ok and report.problems == [] and report.granularity == "fine-grained"
    m = report.map
    assert m is not None and m.id == name and m.routes is None
    targets = Counter((e.source, e.behavior) for e in m.edges)
    assert max(targets.values()) == 1  # a behavior sequence defines the node path


@pytest.mark.parametrize(("name", "coarse"), FINE.items())
def test_fine_map_follows_the_fine_conventions(name: str, coarse: str) -> None:
    m, place = bundled(name), bundled(coarse)
    nodes = m.node_index()
    for node in m.nodes:
        assert node.x is not None and node.y is not None, node.id
        if node.type == "corridor":
            hit = POSITION.fullmatch(node.id)
            assert hit is not None and node.place == hit[1], node.id
    rooms = {(n.id, n.type, n.name) for n in m.nodes if n.type != "corridor"}
    assert rooms == {(n.id, n.type, n.name) for n in place.nodes if n.type != "corridor"}
    assert {n.place for n in m.nodes if n.type == "corridor"} == \
        {n.id for n in place.nodes if n.type == "corridor"}
    for e in m.edges:
        if e.behavior == "cf":  # one step along the heading, both nodes in one corridor
            a, b = POSITION.fullmatch(e.source), POSITION.fullmatch(e.target)
            assert a and b and a[1] == b[1] and a[3] == b[3]
            assert abs(int(a[2]) - int(b[2])) == 1
        if e.behavior in ("ool", "oor"):  # a room's door is half a step from its position
            room, spot = nodes[e.source], nodes[e.target]
            assert room.x is not None and spot.x is not None
            assert room.y is not None and spot.y is not None
            off = abs(room.x - spot.x) + abs(room.y - spot.y)  # half a step, +- the lane
            assert round(off, 2) in (0.38, 0.62), (room.id, spot.id)


@pytest.mark.parametrize(("name", "coarse"), FINE.items())
def test_fine_map_is_its_place_level_maps_layout_refined(name: str, coarse: str) -> None:
    """The twins come from ``navplan maps refine maps/<coarse>.json --from-layout --id <name>``,
    landmarks and all: the place-level maps give their corridor loops' landmarks x/y."""
    refined = refine_layout(bundled(coarse))
    made, mine = refined.map, bundled(name)
    assert [n.model_dump() for n in mine.nodes] == [n.model_dump() for n in made.nodes]
    assert [(e.source, e.behavior, e.target) for e in mine.edges] == \
        [(e.source, e.behavior, e.target) for e in made.edges]
    for a, b in zip(mine.edges, made.edges, strict=True):
        assert a.landmarks == b.landmarks, (a.source, a.behavior, a.target)
    assert refined.loop_marks == 0 and refined.notes() == []


@pytest.mark.parametrize("name", FINE)
def test_fine_map_carries_landmarks_on_its_edges(name: str) -> None:
    m = bundled(name)
    marked = [e for e in m.edges if e.landmarks]
    assert len(marked) >= 8
    assert {e.behavior for e in marked} >= {"cf", "ior"} or {e.behavior for e in marked} >= \
        {"cf", "iol"}
    kinds = {lm.type for e in marked for lm in e.landmarks}
    assert len(kinds) >= 5


@pytest.mark.parametrize(("name", "start", "plan", "places"), FINE_PLANS)
def test_fine_plans_execute_and_project_onto_the_place_level_map(
        name: str, start: str, plan: str, places: str) -> None:
    m = bundled(name)
    g = BehavioralGraph(m)
    (path,) = g.paths(start, plan.split())  # exactly one node path
    place_of = {n.id: n.place_id for n in m.nodes}
    steps = " ".join(f"{b} {place_of[t]}" for b, t in zip(plan.split(), path[1:], strict=True))
    assert f"{start} {steps}" == places
    coarse = BehavioralGraph(bundled(FINE[name]))
    gold_start, gold = parse_answer(places)
    coarse.execute(gold_start, gold)  # the same route runs on the place-level map
