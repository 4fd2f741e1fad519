"""A door found between two landmarks a map marks ("the door on your left between the
bookshelf and the printer"): the reading, the doors between the marks, and the served
plan (app/translator/landmark_marks.py, app/translator/landmark_counts.py)."""

from __future__ import annotations

from collections import Counter

from landmark_plans import FINE, plan

from app.graph.behavioral import BehavioralGraph
from app.translator.landmark_goals import LandmarkGoals, prefer_landmark_goals
from app.translator.landmark_marks import Reading, map_marks, reading
from app.translator.plans import PlanJob, PlanResult

BETWEEN = "Leave the kitchen turning right. Take the door on your left between the " \
    "bookshelf and the printer."
EAST = [f"C-0@{p}:E" for p in range(9)]


def test_the_reading_names_the_two_landmarks_the_door_lies_between() -> None:
    assert reading(BETWEEN).between == ("bookshelf", "printer")
    assert reading(BETWEEN).side == "left"
    assert reading("The door on the right in between two vases.").between == ("vase", "vase")
    assert reading("The door is between a TV and another sofa.").between == ("tv", "sofa")
    # passing between them says where the robot walks, not where the door is
    assert reading("Walk until you pass between a table and a sofa, then stop.").between \
        is None
    assert reading("Walk between the sofas.").between is None  # not two landmarks
    # a door counted from the landmarks is read as counted
    counted = reading("Walk past the sofa and take the first door on your left between the "
                      "sofa and the tv.")
    assert counted.count == 1 and counted.between is None


def test_the_doors_between_are_those_from_one_mark_to_the_nearest_of_the_other() -> None:
    marks = map_marks(FINE)
    # heading east the bookshelf is on the step 4 -> 5 and the printer on 5 -> 6: position
    # 5 lies between, O-3's door on its left; heading west the same position, on the
    # right, from both of the printer's marks (its step and the door of O-6)
    assert marks.by({"bookshelf", "printer"}, reading(BETWEEN)) == Counter({"O-3": 1})
    right = Reading("right", None, between=("bookshelf", "printer"))
    assert marks.by({"bookshelf", "printer"}, right) == Counter({"O-3": 2})
    # heading east the vase nearest the bookshelf is the one by O-2's door (position 3,
    # itself left out): B-0 at 4 is on the right; heading west, the vase of the step
    # 8 -> 7 is nearest, and O-4 and O-3 are on the right; from the bookshelf east to that
    # vase, O-6. A vase further back is never paired: a nearer one comes first.
    vase = Reading("right", None, between=("vase", "bookshelf"))
    assert marks.by({"vase", "bookshelf"}, vase) == Counter(
        {"B-0": 1, "O-4": 1, "O-3": 1, "O-6": 1})
    # between the table (by the kitchen's door) and the photo, on the corner: every door
    # on the left heading east, and none of them from the corner back
    wide = Reading("left", None, between=("table", "photo"))
    assert set(marks.by({"table", "photo"}, wide)) == {"O-1", "O-2", "O-3", "O-4"}


def test_the_plan_is_held_to_the_door_between_the_landmarks() -> None:
    own = plan(["oor", *["cf"] * 5, "ior"], ["K-0", *EAST[:6], "O-6"], -0.4)
    between = plan(["oor", *["cf"] * 5, "iol"], ["K-0", *EAST[:6], "O-3"], -2.0)
    wrong_side = plan(["oor", *["cf"] * 4, "ior"], ["K-0", *EAST[:5], "B-0"], -1.0)

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        return [plan(own.behaviors, own.path, own.score, wrong_side, between)]

    out = prefer_landmark_goals([PlanJob(FINE, "K-0", BETWEEN)], [own], replan,
                                LandmarkGoals({}), BehavioralGraph)
    assert out[0].path == between.path and out[0].held == ("landmark_goals",)
    assert out[0].warnings == ["ends in O-3: it lies between a bookshelf and a printer the "
                               "map marks; the model's likeliest plan ended in O-6"]


def test_with_no_door_between_the_landmarks_the_plan_is_the_models() -> None:
    """The sink is not on this map: nothing lies between it and the printer, so nothing
    votes, and the plan stands."""
    text = "Leave the kitchen turning right. Take the door on your left between the sink " \
        "and the printer."
    own = plan(["oor", *["cf"] * 5, "ior"], ["K-0", *EAST[:6], "O-6"], -0.4)
    out = prefer_landmark_goals([PlanJob(FINE, "K-0", text)], [own], lambda jobs: [own],
                                LandmarkGoals({}), BehavioralGraph)
    assert out[0] is own
