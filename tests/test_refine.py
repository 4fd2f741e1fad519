"""``refine_map`` and ``navplan maps refine``: the dataset's 88 maps refined from their train
and dev routes, checked against ``maps-fine/``; contradictions, groups and errors on small
maps written here."""

from __future__ import annotations

import itertools
import json
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from app.cli import app
from app.data.dataset import DEFAULT_DATA_DIR, format_answer, load_split
from app.maps.schema import NavMap
from app.maps.validate import validate_map
from app.refine import NoRoutes, NotPlaceLevel, RouteConflict, refine_map, signs
from app.refine.orient import turned

FINE_DIR = DEFAULT_DATA_DIR / "maps-fine"
needs_data = pytest.mark.skipif(not FINE_DIR.is_dir() or not (DEFAULT_DATA_DIR / "maps").is_dir(),
                                reason=f"dataset maps not found at {DEFAULT_DATA_DIR}")
TURNS = frozenset({"lt", "rt", "sp", "chl", "chr", "chs"})
NODE = re.compile(r"^(?P<group>[^@]+)@(?P<pos>\d+):(?P<heading>[ENWS])$")


# -- helpers: executing a place-level plan, and the attachments of a fine map -------------

def execute(fine: dict[str, Any], plan: str) -> str | None:
    """Run a plan's behaviors from its start on a fine map; None when every step reaches the
    plan's place, else what went wrong."""
    step = {(e["source"], e["behavior"]): e["target"] for e in fine["edges"]}
    place = {n["id"]: n.get("place") or n["id"] for n in fine["nodes"]}
    tokens = plan.split()
    here = tokens[0]
    if here not in place:
        return f"no start {here}"
    for k in range(1, len(tokens), 2):
        here = step.get((here, tokens[k]), "")
        if place.get(here) != tokens[k + 1]:
            return f"step {(k + 1) // 2}: {tokens[k]} reaches {here or 'nothing'}"
    return None


def attachments(fine: dict[str, Any]) -> dict[tuple[str, ...], tuple[str, int]]:
    """(group, position) of every door (``("door", room)``) and junction
    (``("junction", corridor, other)``) of a fine map."""
    out: dict[tuple[str, ...], tuple[str, int]] = {}
    for e in fine["edges"]:
        if e["behavior"] == "ool":
            m = NODE.match(e["target"])
            assert m, e
            out[("door", e["source"])] = (m["group"], int(m["pos"]))
        elif e["behavior"] in TURNS:
            a, b = NODE.match(e["source"]), NODE.match(e["target"])
            assert a and b, e
            key = ("junction", a["group"].split("#")[0], b["group"].split("#")[0])
            out[key] = (a["group"], int(a["pos"]))
    return out


def count_disagreements(mine: dict[str, Any], ref: dict[str, Any]) -> list[str]:
    """Pairs of attachments in one group of ``ref`` whose cf count ``mine`` gives otherwise
    (or does not give: split into two groups)."""
    a, b = attachments(mine), attachments(ref)
    out = []
    for x, y in itertools.combinations(sorted(b), 2):
        if b[x][0] != b[y][0]:
            continue
        want = abs(b[x][1] - b[y][1])
        if x not in a or y not in a or a[x][0] != a[y][0]:
            out.append(f"{x} and {y}: {want} steps apart, not in one refined group")
        elif abs(a[x][1] - a[y][1]) != want:
            out.append(f"{x} and {y}: {abs(a[x][1] - a[y][1])} steps, not {want}")
    return out


def rotated(fine: dict[str, Any], quarter_turns: int) -> set[tuple[str, str, str]]:
    """The edges of a fine map turned by quarter turns to the left (:func:`turned`)."""
    return {(e.source, e.behavior, e.target)
            for e in turned(NavMap.model_validate(fine), quarter_turns).edges}


# -- the dataset's maps -----------------------------------------------------------------

@pytest.fixture(scope="module")
def refined() -> dict[str, tuple[list[str], dict[str, Any]]]:
    """Every dataset map refined from its train and dev routes: (routes, fine map)."""
    routes: dict[str, list[str]] = defaultdict(list)
    maps: dict[str, NavMap] = {}
    for split in ("train", "dev"):
        examples, split_maps = load_split(DEFAULT_DATA_DIR, split, verify=False)
        maps.update(split_maps)
        for ex in examples:
            routes[ex.map_id].append(format_answer(ex.start, ex.plan))
    out = {}
    for map_id, plans in sorted(routes.items()):
        doc = maps[map_id].model_dump(exclude_none=True)
        doc["routes"] = [{"plan": p} for p in plans]
        fine = refine_map(NavMap.model_validate(doc)).map
        out[map_id] = (plans, fine.model_dump(exclude_none=True))
    return out


@needs_data
def test_all_88_maps_refine_and_every_route_executes_exactly(refined: Any) -> None:
    assert len(refined) == 88
    failures = [f"{map_id} routes[{i}]: {why}" for map_id, (plans, fine) in refined.items()
                for i, plan in enumerate(plans) if (why := execute(fine, plan)) is not None]
    assert sum(len(plans) for plans, _ in refined.values()) == 8094 + 1011
    assert not failures, "\n".join(failures[:20])


@needs_data
def test_refined_maps_agree_with_maps_fine_on_every_count(refined: Any) -> None:
    pairs = 0
    bad = []
    for map_id, (_, fine) in refined.items():
        ref = json.loads((FINE_DIR / f"{map_id}.json").read_text(encoding="utf-8"))
        got = attachments(ref)
        pairs += sum(1 for x, y in itertools.combinations(got, 2) if got[x][0] == got[y][0])
        bad += [f"{map_id}: {d}" for d in count_disagreements(fine, ref)]
    assert pairs > 8000
    assert not bad, "\n".join(bad[:20])


@needs_data
def test_refined_maps_are_maps_fine_up_to_the_frame(refined: Any) -> None:
    """Which way the map faces is unknown to routes: one turn of the whole map matches."""
    for map_id, (_, fine) in refined.items():
        ref = json.loads((FINE_DIR / f"{map_id}.json").read_text(encoding="utf-8"))
        assert sorted(n["id"].split("@")[0] for n in fine["nodes"]) == \
            sorted(n["id"].split("@")[0] for n in ref["nodes"]), map_id
        want = {(e["source"], e["behavior"], e["target"]) for e in ref["edges"]}
        assert any(rotated(fine, r) == want for r in range(4)), map_id
        report = validate_map(fine)
        assert report.ok and report.granularity == "fine-grained", (map_id, report.errors)


def test_the_comparison_catches_a_wrong_count() -> None:
    ref = {"edges": [{"source": "O-1", "behavior": "ool", "target": "C-1@0:E"},
                     {"source": "O-2", "behavior": "ool", "target": "C-1@2:E"}]}
    wrong = {"edges": [{"source": "O-1", "behavior": "ool", "target": "C-1@0:E"},
                       {"source": "O-2", "behavior": "ool", "target": "C-1@1:E"}]}
    assert count_disagreements(ref, ref) == []
    assert count_disagreements(wrong, ref) == [
        "('door', 'O-1') and ('door', 'O-2'): 1 steps, not 2"]


# -- small maps -------------------------------------------------------------------------

def place_map(routes: list[str], map_id: str = "hand") -> NavMap:
    """The place-level map of exactly the steps of ``routes``, with them as its routes."""
    kinds = {"O": "office", "R": "room", "K": "kitchen", "C": "corridor", "H": "hall"}
    edges, nodes = set(), set()
    for plan in routes:
        t = plan.split()
        nodes.update(t[0::2])
        edges.update((t[k - 1], t[k], t[k + 1]) for k in range(1, len(t), 2))
    return NavMap.model_validate({
        "id": map_id, "nodes": [{"id": n, "type": kinds[n[0]]} for n in sorted(nodes)],
        "edges": [{"source": s, "behavior": b, "target": d} for s, b, d in sorted(edges)],
        "routes": [{"plan": p} for p in routes]})


def triples(m: NavMap) -> set[str]:
    return {f"{e.source} {e.behavior} {e.target}" for e in m.edges}


L_SHAPE = ["O-1 oor C-1 cf C-1 cf C-1 lt C-2 cf C-2 iol R-1",
           "R-1 oor C-2 cf C-2 rt C-1 cf C-1 cf C-1 ior O-2"]


def test_an_l_shaped_floor_gets_positions_door_sides_turns_and_their_mirrors() -> None:
    refined = refine_map(place_map(L_SHAPE))
    fine = refined.map
    assert [n.id for n in fine.nodes if n.place == "C-1"] == [
        "C-1@0:W", "C-1@0:E", "C-1@1:W", "C-1@1:E", "C-1@2:W", "C-1@2:E"]
    got = triples(fine)
    assert got == {
        "O-1 oor C-1@0:E", "O-1 ool C-1@0:W", "C-1@0:W iol O-1", "C-1@0:E ior O-1",
        "O-2 ool C-1@0:E", "O-2 oor C-1@0:W", "C-1@0:E iol O-2", "C-1@0:W ior O-2",
        "O-1 oio O-2", "O-2 oio O-1",  # O-1 and O-2 face each other
        "C-1@0:E cf C-1@1:E", "C-1@1:E cf C-1@2:E", "C-1@2:W cf C-1@1:W",
        "C-1@1:W cf C-1@0:W", "C-2@0:N cf C-2@1:N", "C-2@1:S cf C-2@0:S",
        "C-1@2:E lt C-2@0:N", "C-2@0:S rt C-1@2:W",  # the turn, and the turn driven back
        "R-1 ool C-2@1:N", "R-1 oor C-2@1:S", "C-2@1:N iol R-1", "C-2@1:S ior R-1"}
    report = validate_map(fine.model_dump(exclude_none=True))
    assert report.ok and report.granularity == "fine-grained" and fine.routes is None
    assert refined.summary() == ("13 nodes, 22 edges from 2 routes: 2 corridors as 2 groups, "
                                 "3 rooms")
    for plan in L_SHAPE:
        assert execute(fine.model_dump(), plan) is None
    xy = {n.id: (n.x, n.y) for n in fine.nodes}
    assert xy["C-1@2:E"] == (2.0, -0.12) and xy["C-2@0:N"] == (2.12, 0.0)  # one junction
    assert xy["O-1"] == (0.0, -0.5) and xy["O-2"] == (0.0, 0.5)  # beside their doors
    assert xy["R-1"] == (1.5, 1.0)


def test_routes_that_count_differently_between_two_doors_are_named() -> None:
    routes = ["O-1 oor C-1 cf C-1 cf C-1 iol R-1", "K-1 oor C-1 iol O-1",
              "O-1 oor C-1 cf C-1 iol R-1"]
    with pytest.raises(RouteConflict) as err:
        refine_map(place_map(routes))
    assert err.value.routes == [0, 2]
    assert str(err.value) == (
        "routes contradict (the cf counts between these doors and junctions do not add up): "
        "routes[0]: 2 cf steps along C-1 from the door of O-1 to the door of R-1; "
        "routes[2]: 1 cf step along C-1 from the door of O-1 to the door of R-1")
    assert [p.location for p in err.value.problems] == ["routes[0]", "routes[2]"]


def test_a_cycle_of_three_routes_is_named_whole() -> None:
    routes = ["O-1 oor C-1 cf C-1 cf C-1 iol R-1", "R-1 oor C-1 cf C-1 iol K-1",
              "O-1 oor C-1 cf C-1 cf C-1 cf C-1 cf C-1 iol K-1"]
    with pytest.raises(RouteConflict) as err:
        refine_map(place_map(routes))
    assert err.value.routes == [0, 1, 2]


@pytest.mark.parametrize(("routes", "what", "named"), [
    (["O-1 oor C-1 cf C-1 iol R-1", "O-1 ool C-1 cf C-1 iol R-1"],
     "no choice of the way each run heads", [0, 1]),
    (["O-1 oor C-1 lt C-2 iol R-1", "O-2 oor C-1 sp C-2 iol R-2"],
     "which corridors meet square", [0, 1]),
    (["O-1 oor C-1 cf C-1 iol R-1", "O-1 oor C-1 cf C-1 iol O-2"],
     "'iol' from C-1@1:E would lead to both", [0, 1]),
    (["O-1 oor C-1 iol R-1", "O-1 oor C-2 iol R-2"], "O-1 has doors on C-1 and C-2", [0, 1]),
    (["O-1 oor C-1 cf C-1 ior O-2", "O-1 oio O-2"],  # one side, yet facing each other
     "no choice of the way each run heads", [0, 1]),
    (["K-1 oor C-1 cf C-1 iol O-1", "O-1 oor C-1 cf C-1 iol O-2", "O-2 oio O-1"],
     "the cf counts", [1, 2]),
])
def test_each_kind_of_contradiction_names_its_routes(routes: list[str], what: str,
                                                     named: list[int]) -> None:
    with pytest.raises(RouteConflict) as err:
        refine_map(place_map(routes))
    assert what in err.value.what and err.value.routes == named


@pytest.mark.parametrize(("routes", "text"), [
    (["O-1 oor C-1 lt C-1"], "step 2: 'lt' from C-1 into itself"),
    (["O-1 oor C-1 cf C-2 iol R-1"], "step 2: 'cf' from C-1 to C-2"),
])
def test_a_step_no_geometry_holds_is_named(routes: list[str], text: str) -> None:
    with pytest.raises(RouteConflict, match=r"^routes\[0\] cannot be refined") as err:
        refine_map(place_map(routes))
    assert err.value.problems[0].message.startswith(text)


def test_a_room_reached_only_by_oio_gets_the_door_opposite() -> None:
    routes = ["O-1 oor C-1 cf C-1 iol R-1", "R-1 oio O-3"]
    fine = refine_map(place_map(routes)).map
    where = attachments(fine.model_dump())
    assert where[("door", "O-3")] == where[("door", "R-1")] == ("C-1", 1)
    out = {(e.source, e.behavior): e.target for e in fine.edges}
    assert out[("O-3", "ool")] == out[("R-1", "oor")]  # the other side of the corridor
    assert out[("O-3", "oio")] == "R-1" and out[("R-1", "oio")] == "O-3"


def test_doors_no_route_links_keep_a_group_of_their_own() -> None:
    routes = ["O-1 oor C-1 cf C-1 iol O-2", "R-1 oor C-1 cf C-1 cf C-1 iol R-2"]
    refined = refine_map(place_map(routes))
    groups = sorted({n.id.split("@")[0] for n in refined.map.nodes if n.place == "C-1"})
    assert groups == ["C-1#0", "C-1#1"] and (refined.groups, refined.corridors) == (2, 1)
    door = {e.source: e.target for e in refined.map.edges if e.behavior == "ool"}
    assert door["O-1"].startswith("C-1#0@") and door["O-2"].startswith("C-1#0@")
    assert door["R-1"].startswith("C-1#1@") and door["R-2"].startswith("C-1#1@")
    for plan in routes:
        assert execute(refined.map.model_dump(), plan) is None
    assert validate_map(refined.map.model_dump(exclude_none=True)).ok


@pytest.mark.parametrize("work", [signs.MAX_WORK, 0])  # searched whole, or one at a time
def test_an_order_the_routes_leave_open_is_the_most_compact(
        work: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Nothing says on which side of the junction O-3 lies; the shorter corridor wins."""
    monkeypatch.setattr(signs, "MAX_WORK", work)
    routes = ["O-1 oor C-1 cf C-1 cf C-1 lt C-2 iol R-1",
              "R-2 ool C-2 cf C-2 rt C-1 cf C-1 iol O-3"]
    fine = refine_map(place_map(routes)).map
    where = attachments(fine.model_dump())
    assert where[("door", "O-1")] == ("C-1", 0) and where[("door", "O-3")] == ("C-1", 1)
    for plan in routes:
        assert execute(fine.model_dump(), plan) is None


def test_a_map_without_routes_or_already_fine_is_refused() -> None:
    bare = place_map(["O-1 oor C-1 iol R-1"]).model_copy(update={"routes": None})
    with pytest.raises(NoRoutes, match="no driven routes"):
        refine_map(bare)
    fine = refine_map(place_map(["O-1 oor C-1 iol R-1"])).map
    with pytest.raises(NotPlaceLevel, match="fine-grained already"):
        refine_map(fine.model_copy(update={"routes": [{"plan": "O-1"}]}))


def test_places_no_route_touches_are_left_out_and_counted() -> None:
    m = place_map(["O-1 oor C-1 iol R-1"])
    doc = m.model_dump(exclude_none=True)
    doc["nodes"].append({"id": "O-9", "type": "office"})
    doc["edges"].append({"source": "O-9", "behavior": "ool", "target": "C-1"})
    refined = refine_map(NavMap.model_validate(doc))
    assert refined.left_out == ("O-9",) and "O-9" not in {n.id for n in refined.map.nodes}
    assert refined.summary().endswith("; 1 places no route touches left out")


def test_landmarks_a_fine_map_cannot_place_are_counted_and_the_rest_kept() -> None:
    doc = place_map(["O-1 oor C-1 iol R-1"]).model_dump(exclude_none=True)
    marks = {("C-1", "cf"): [{"type": "vase", "side": "left"}, {"type": "lamp", "side": "right"}],
             ("O-1", "oor"): [{"type": "printer", "side": "right"}]}
    doc["edges"] = [*doc["edges"], {"source": "C-1", "behavior": "cf", "target": "C-1"}]
    for e in doc["edges"]:
        e["landmarks"] = marks.get((e["source"], e["behavior"]), [])
    refined = refine_map(NavMap.model_validate(doc))
    assert refined.loop_marks == 2
    assert refined.notes() == ["2 landmarks on corridor loops (cf) left out: a loop says "
                               "no position along its corridor; give them x/y and refine "
                               "from the map's layout, or mark them on the edge into or out "
                               "of the room they stand by"]
    assert refined.summary().endswith(refined.notes()[0])
    kept = [(e.source, lm.type) for e in refined.map.edges for lm in e.landmarks]
    assert kept == [("O-1", "printer")]
    assert refine_map(place_map(["O-1 oor C-1 iol R-1"])).notes() == []


# -- the command ------------------------------------------------------------------------

runner = CliRunner()


def test_cli_writes_the_fine_map_and_one_summary_line(tmp_path: Path) -> None:
    src, out = tmp_path / "in.json", tmp_path / "out.json"
    src.write_text(place_map(L_SHAPE).model_dump_json(exclude_none=True))
    result = runner.invoke(app, ["maps", "refine", str(src), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert result.stdout == f"wrote {out}: 13 nodes, 22 edges from 2 routes: 2 corridors as " \
                            "2 groups, 3 rooms\n"
    doc = json.loads(out.read_text())
    assert "routes" not in doc and validate_map(doc).granularity == "fine-grained"


@pytest.mark.parametrize(("routes", "message"), [
    (["O-1 oor C-1 cf C-1 iol R-1", "O-1 oor C-1 cf C-1 cf C-1 iol R-1"],
     "routes contradict (the cf counts between these doors and junctions do not add up): "
     "routes[0]: 1 cf step along C-1"),
    ([], "invalid map: routes: map 'hand' has no driven routes"),
])
def test_cli_exits_1_and_writes_nothing_on_bad_routes(tmp_path: Path, routes: list[str],
                                                      message: str) -> None:
    m = place_map(routes or ["O-1 oor C-1 iol R-1"])
    if not routes:
        m = m.model_copy(update={"routes": None})
    src, out = tmp_path / "in.json", tmp_path / "out.json"
    src.write_text(m.model_dump_json(exclude_none=True))
    result = runner.invoke(app, ["maps", "refine", str(src), "-o", str(out)])
    assert result.exit_code == 1 and not out.exists()
    assert result.stderr.startswith(f"error: {src}: {message}"), result.stderr
    assert "Traceback" not in result.output
