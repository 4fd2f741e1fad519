"""Landmarks a layout places: a ``cf`` loop's landmarks with x/y, marked on the layout
twin's corridor steps or doors (``app/refine/layout_marks.py``)."""

from __future__ import annotations

import json
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from test_layout_routes import corner_doc

from app.maps.schema import NavMap
from app.maps.validate import validate_map
from app.refine.orient import refine_layout


def _marked(doc: dict[str, Any], *marks: dict[str, Any]) -> NavMap:
    doc = json.loads(json.dumps(doc))
    loop = next(e for e in doc["edges"] if e["behavior"] == "cf" and e["source"] == "C-1")
    loop["landmarks"] = list(marks)
    return NavMap.model_validate(doc)


def _marks(navmap: NavMap) -> dict[str, list[tuple[str, str]]]:
    """Every marked edge of the layout twin: ``"C-1@0:E cf C-1@1:E" -> [(type, side)]``."""
    twin = refine_layout(navmap).map
    return {f"{e.source} {e.behavior} {e.target}": [(lm.type, lm.side) for lm in e.landmarks]
            for e in twin.edges if e.landmarks}


def test_a_loop_landmark_between_two_doors_marks_the_step_between_them_both_ways() -> None:
    # C-1 runs east: O-1 (north, x 0) and O-2 (south, x 0.8) at position 0, O-3 (north,
    # x 4) at 1, the turn into C-2 at x 6 at 2. A vase north of the line at x 2:
    navmap = _marked(corner_doc(), {"type": "vase", "side": "right", "x": 2, "y": 0.5})
    assert _marks(navmap) == {"C-1@0:E cf C-1@1:E": [("vase", "left")],
                              "C-1@1:W cf C-1@0:W": [("vase", "right")]}
    assert refine_layout(navmap).notes() == []


def test_a_loop_landmark_at_a_door_on_its_side_marks_the_edges_into_that_room() -> None:
    navmap = _marked(corner_doc(), {"type": "lamp", "side": "left", "x": 4.3, "y": 1})
    assert _marks(navmap) == {"C-1@1:E iol O-3": [("lamp", "left")],
                              "C-1@1:W ior O-3": [("lamp", "right")]}


def test_a_loop_landmark_at_a_position_without_a_door_on_its_side_marks_the_steps_into_it(
        ) -> None:
    navmap = _marked(corner_doc(), {"type": "sofa", "side": "left", "x": 4, "y": -1})
    assert _marks(navmap) == {"C-1@0:E cf C-1@1:E": [("sofa", "right")],
                              "C-1@2:W cf C-1@1:W": [("sofa", "left")]}


def test_a_loop_landmark_past_the_last_door_stands_at_the_corridors_end() -> None:
    navmap = _marked(corner_doc(), {"type": "tv", "side": "left", "x": -5, "y": 1})
    assert _marks(navmap) == {"C-1@0:E iol O-1": [("tv", "left")],
                              "C-1@0:W ior O-1": [("tv", "right")]}


def test_on_the_corridors_line_a_landmark_keeps_its_side_and_several_keep_their_order(
        ) -> None:
    navmap = _marked(corner_doc(), {"type": "clock", "side": "left", "x": 3, "y": 0},
                     {"type": "vase", "side": "left", "x": 1.5, "y": -1})
    marks = _marks(navmap)
    assert marks["C-1@0:E cf C-1@1:E"] == [("vase", "right"), ("clock", "left")]
    assert marks["C-1@1:W cf C-1@0:W"] == [("clock", "left"), ("vase", "left")]


def test_a_north_south_corridor_sides_its_landmarks_by_east_and_west() -> None:
    doc = corner_doc()
    loop = next(e for e in doc["edges"] if e["behavior"] == "cf" and e["source"] == "C-2")
    loop["landmarks"] = [{"type": "shoes", "side": "left", "x": 7, "y": 1.5}]  # east of C-2
    marks = _marks(NavMap.model_validate(doc))
    assert marks == {"C-2@0:N cf C-2@1:N": [("shoes", "right")],
                     "C-2@1:S cf C-2@0:S": [("shoes", "left")]}


def test_loop_landmarks_without_x_y_are_left_out_and_the_note_says_how_to_place_them(
        ) -> None:
    navmap = _marked(corner_doc(), {"type": "vase", "side": "left"},
                     {"type": "lamp", "side": "left", "x": 2, "y": 1})
    refined = refine_layout(navmap)
    assert refined.loop_marks == 1
    assert "1 landmark on corridor loops (cf) left out" in refined.notes()[0]
    assert "give them x/y and refine from the map's layout" in refined.notes()[0]
    assert _marks(navmap) == {"C-1@0:E cf C-1@1:E": [("lamp", "left")],
                              "C-1@1:W cf C-1@0:W": [("lamp", "right")]}


def test_a_landmark_with_x_but_not_y_is_an_error_at_its_location() -> None:
    doc = corner_doc()
    doc["edges"][0]["landmarks"] = [{"type": "vase", "side": "left", "x": 2}]
    report = validate_map(doc)
    assert not report.ok
    [problem] = report.errors
    assert problem.location == "edges[0].landmarks[0]"
    assert "x and y together" in problem.message and "only x" in problem.message


@settings(max_examples=60, deadline=None)
@given(gaps=st.lists(st.floats(1.5, 6.0), min_size=2, max_size=6),
       pick=st.integers(0, 10), t=st.floats(0.2, 0.8), north=st.booleans())
def test_a_landmark_between_any_two_neighbouring_doors_marks_the_step_between_them(
        gaps: list[float], pick: int, t: float, north: bool) -> None:
    """Doors north of an east-running corridor at any spacing above SAME_POSITION: a
    landmark anywhere between two neighbours (away from both) lies on the step from the
    first one's position to the next, on its side heading east and the other heading
    west."""
    xs = [sum(gaps[:i]) for i in range(len(gaps) + 1)]
    rooms = [f"O-{i}" for i in range(len(xs))]
    doc: dict[str, Any] = {"id": "line", "nodes": [
        {"id": "C-1", "type": "corridor", "x": xs[-1] / 2, "y": 0}] + [
        {"id": r, "type": "office", "x": x, "y": 2} for r, x in zip(rooms, xs, strict=True)],
        "edges": [{"source": "C-1", "behavior": "cf", "target": "C-1"}]}
    for r in rooms:
        doc["edges"] += [{"source": r, "behavior": "ool", "target": "C-1"},
                         {"source": r, "behavior": "oor", "target": "C-1"},
                         {"source": "C-1", "behavior": "iol", "target": r},
                         {"source": "C-1", "behavior": "ior", "target": r}]
    i = pick % (len(xs) - 1)
    x = xs[i] + t * (xs[i + 1] - xs[i])
    near = min(abs(x - xs[i]), abs(x - xs[i + 1]))
    side = "left" if north else "right"
    doc["edges"][0]["landmarks"] = [{"type": "vase", "side": "left", "x": x,
                                     "y": 1 if north else -1}]
    marks = _marks(NavMap.model_validate(doc))
    other = "right" if north else "left"
    if near <= 0.5:  # that close it stands at the door's position: by the door on its
        # side (north), or else on the steps that arrive there
        j = i if abs(x - xs[i]) <= abs(x - xs[i + 1]) else i + 1
        want = {f"C-1@{j}:E iol O-{j}": [("vase", "left")],
                f"C-1@{j}:W ior O-{j}": [("vase", "right")]} if north else {
            **({f"C-1@{j - 1}:E cf C-1@{j}:E": [("vase", "right")]} if j > 0 else {}),
            **({f"C-1@{j + 1}:W cf C-1@{j}:W": [("vase", "left")]} if j < len(xs) - 1
               else {})}
        assert marks == want
        return
    assert marks == {f"C-1@{i}:E cf C-1@{i + 1}:E": [("vase", side)],
                     f"C-1@{i + 1}:W cf C-1@{i}:W": [("vase", other)]}


def test_a_map_drawn_to_scale_warns_of_loop_landmarks_without_x_y() -> None:
    doc = corner_doc()
    doc["edges"][0]["landmarks"] = [{"type": "vase", "side": "left"},
                                    {"type": "lamp", "side": "left", "x": 2, "y": 1}]
    report = validate_map(doc)
    assert report.ok
    [warning] = report.warnings
    assert warning.location == "edges[0].landmarks"
    assert warning.message.startswith("1 of the 2 landmarks on C-1's corridor loop give no x/y")
    doc["edges"][0]["landmarks"][0].update(x=1, y=1)
    assert validate_map(doc).warnings == []
    for node in doc["nodes"]:  # without a layout the loop's marks are all it can say
        node.pop("x"), node.pop("y")
    doc["edges"][0]["landmarks"] = [{"type": "vase", "side": "left"}]
    assert [w.location for w in validate_map(doc).warnings] == ["(map)"]  # counts unknown
