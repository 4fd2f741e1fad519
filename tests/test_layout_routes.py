"""Refining from a layout: the routes a map's x/y implies, ``refine_layout`` and
``navplan maps refine --from-layout``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from app.cli import app
from app.graph.behavioral import BehavioralGraph
from app.maps.schema import NavMap
from app.refine import RouteConflict
from app.refine.layout_routes import LayoutError, layout_routes
from app.refine.orient import refine_layout

runner = CliRunner()


def _room(rid: str, x: float, y: float) -> dict[str, Any]:
    return {"id": rid, "type": "office", "x": x, "y": y}


def _doors(hall: str, *rooms: str) -> list[dict[str, str]]:
    out = [{"source": hall, "behavior": "cf", "target": hall}]
    for r in rooms:
        out += [{"source": r, "behavior": b, "target": hall} for b in ("ool", "oor")]
        out += [{"source": hall, "behavior": b, "target": r} for b in ("iol", "ior")]
    return out


def corner_doc() -> dict[str, Any]:
    """C-1 runs east (O-1 north at x 0, O-2 south at x 0.8, O-3 north at x 4), then turns
    left at x 6 into C-2, which runs north past O-4 (east, y 3)."""
    return {"id": "corner", "nodes": [
        {"id": "C-1", "type": "corridor", "x": 3, "y": 0},
        {"id": "C-2", "type": "corridor", "x": 6, "y": 3},
        _room("O-1", 0, 2), _room("O-2", 0.8, -2), _room("O-3", 4, 2), _room("O-4", 8, 3)],
        "edges": _doors("C-1", "O-1", "O-2", "O-3") + _doors("C-2", "O-4") + [
            {"source": "C-1", "behavior": "lt", "target": "C-2"},
            {"source": "C-2", "behavior": "rt", "target": "C-1"}]}


def test_layout_routes_count_positions_between_doors_and_through_the_turn() -> None:
    plans = layout_routes(NavMap.model_validate(corner_doc()))
    # O-1 and O-2 face each other (0.8 apart): one position, so no cf between them
    assert "O-1 ool C-1 ior O-2" in plans
    assert "O-2 oor C-1 cf C-1 iol O-3" in plans
    # O-3 (position 1) to the junction (position 2), left, then one step to O-4 (on the right)
    assert "O-3 ool C-1 cf C-1 lt C-2 cf C-2 ior O-4" in plans


def test_refine_layout_faces_the_layouts_way_and_runs_its_routes() -> None:
    navmap = NavMap.model_validate(corner_doc())
    fine = refine_layout(navmap).map
    g = BehavioralGraph(fine)
    for plan in layout_routes(navmap):
        tokens = plan.split()
        g.lift(tokens[0], list(zip(tokens[1::2], tokens[2::2], strict=True)))  # runs exactly
    xy = {n.id: (n.x, n.y) for n in fine.nodes}
    assert xy["O-1"][1] > xy["O-2"][1]  # north stays north
    assert xy["O-4"][0] > xy["O-3"][0] and xy["O-4"][1] > xy["O-1"][1]  # up the corridor east
    assert "C-1@0:E" in xy and "C-2@0:N" in xy  # numbers grow east and north


def test_a_node_without_coordinates_is_named() -> None:
    doc = corner_doc()
    del doc["nodes"][3]["x"]  # O-2
    with pytest.raises(LayoutError, match="node 'O-2' has no x/y"):
        layout_routes(NavMap.model_validate(doc))


def test_a_turn_the_layout_cannot_make_is_named() -> None:
    doc = corner_doc()
    doc["nodes"][1].update(x=12, y=0)  # C-2 now in line with C-1, east of it
    doc["nodes"][-1].update(x=14, y=2)
    with pytest.raises(LayoutError, match="'C-1 lt C-2'.*in line with 'C-1'"):
        layout_routes(NavMap.model_validate(doc))


def test_a_layout_that_gives_no_route_and_no_driven_routes_is_named() -> None:
    """One office on one corridor: no two doors to walk between, no turn, no routes."""
    doc = {"id": "tiny", "nodes": [{"id": "C-1", "type": "corridor", "x": 0, "y": 0},
                                   _room("O-1", 0, 2)], "edges": _doors("C-1", "O-1")}
    with pytest.raises(LayoutError) as err:
        refine_layout(NavMap.model_validate(doc))
    (problem,) = err.value.problems
    assert problem.location == "edges"
    assert problem.message.startswith("map 'tiny': its layout gives no route to solve")


def test_driven_routes_that_contradict_the_layout_are_a_conflict() -> None:
    doc = corner_doc()
    doc["routes"] = [{"plan": "O-1 ool C-1 cf C-1 cf C-1 cf C-1 iol O-3"}]  # the layout: 1 cf
    with pytest.raises(RouteConflict):
        refine_layout(NavMap.model_validate(doc))


def test_cli_refine_from_layout_writes_the_fine_map_under_a_new_id(tmp_path: Path) -> None:
    src = tmp_path / "corner.json"
    src.write_text(json.dumps(corner_doc()))
    out = tmp_path / "corner-fine.json"
    args = ["maps", "refine", str(src), "-o", str(out)]
    no_routes = runner.invoke(app, args)
    assert no_routes.exit_code == 1 and "no driven routes" in no_routes.output
    assert not out.exists()
    done = runner.invoke(app, [*args, "--from-layout", "--id", "corner-fine"])
    assert done.exit_code == 0, done.output
    fine = json.loads(out.read_text())
    assert fine["id"] == "corner-fine" and "routes" not in fine
    assert {n["id"] for n in fine["nodes"]} >= {"O-1", "O-4", "C-1@0:E"}
    bad = runner.invoke(app, [*args, "--from-layout", "--id", "no spaces"])
    assert bad.exit_code == 1 and "--id 'no spaces'" in bad.output
