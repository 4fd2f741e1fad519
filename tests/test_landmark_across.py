"""A door found across the corridor from a landmark a map marks ("the room opposite the
printer"): the reading, the doors across from each mark, and the served plan
(app/translator/landmark_marks.py, app/translator/landmark_goals.py)."""

from __future__ import annotations

from collections import Counter

from landmark_plans import FINE, MAPS, plan

from app.graph.behavioral import BehavioralGraph
from app.maps import load_map
from app.maps.schema import Landmark
from app.translator.landmark_goals import (
    BEAM,
    COUNTED_BEAM,
    LandmarkGoals,
    prefer_landmark_goals,
)
from app.translator.landmark_marks import map_marks, reading
from app.translator.plans import PlanJob, PlanResult

OPPOSITE = "Leave office 4 turning right and go down the hall. Take the door opposite the printer."
OWN = plan(["oor", "cf", "iol"], ["O-4", "C-0@7:W", "C-0@6:W", "O-6"], -0.3)  # by the printer
ACROSS = plan(["oor", "cf", "cf", "ior"], ["O-4", "C-0@7:W", "C-0@6:W", "C-0@5:W", "O-3"],
              -2.5)
NEAR = plan(["oor", "iol"], ["O-4", "C-0@7:W", "O-5"], -1.0)


def test_the_reading_finds_a_door_across_from_a_landmark() -> None:
    for text in ("Walk on. Take the door opposite the printer.",
                 "Go up the hall. Enter the room across from the two lamps.",
                 "Turn left. The sink is directly across from the door you want.",
                 "Walk on. It is opposite to a TV."):
        assert reading(text).across, text
    for text in ("Cross the hall into the corridor on the opposite side, past the vase.",
                 "Walk across the hall and enter the door by the vase.",
                 "Go across from office 2 and stop by the lamp.",
                 "Pass the printer and take the second door on your left across from it."):
        assert not reading(text).across, text


def test_the_doors_across_from_each_mark_are_on_the_other_side_of_the_corridor() -> None:
    marks = map_marks(FINE)
    # a table by the kitchen's door: office 0's opens across from it
    assert marks.across["table"] == Counter({"O-0": 1})
    # a bookshelf between the positions of B-0 and O-3 on the left heading east: the door
    # on the right at either end, seen both ways
    assert marks.across["bookshelf"] == Counter({"B-0": 2})
    # a printer between O-3 and O-6 on the right, and one by O-6's door, across from which
    # no door opens
    assert marks.across["printer"] == Counter({"O-3": 2})
    assert marks.across["clock"] == Counter({"R-1": 1})  # by O-7's door in the other corridor
    assert "photo" not in marks.across  # on a corner, no door at either end
    assert map_marks(load_map(MAPS / "office-floor.json")).across == {}  # one node a corridor


def test_the_plan_is_held_to_the_door_across_from_the_landmark() -> None:
    asked: list[list[int]] = []

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        asked.append([j.beam_size for j in jobs])
        return [plan(OWN.behaviors, OWN.path, OWN.score, NEAR, ACROSS)]

    out = prefer_landmark_goals([PlanJob(FINE, "O-4", OPPOSITE)], [OWN], replan,
                                LandmarkGoals({}), BehavioralGraph)
    assert asked == [[BEAM]]
    assert out[0].path == ACROSS.path and out[0].held == ("landmark_goals",)
    assert out[0].warnings == ["ends in O-3: the map marks a printer across from it; the "
                               "model's likeliest plan ended in O-6"]


def test_a_wider_beam_is_searched_where_the_first_holds_no_door_across() -> None:
    asked: list[list[int]] = []

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        asked.append([j.beam_size for j in jobs])
        wide = jobs[0].beam_size == COUNTED_BEAM
        return [plan(OWN.behaviors, OWN.path, OWN.score, NEAR, *([ACROSS] if wide else []))]

    out = prefer_landmark_goals([PlanJob(FINE, "O-4", OPPOSITE)], [OWN], replan,
                                LandmarkGoals({}), BehavioralGraph)
    assert asked == [[BEAM], [COUNTED_BEAM]]
    assert out[0].goal == "O-3"


def test_no_beam_of_16_is_searched_for_a_door_across() -> None:
    """Only a door counted from a landmark widens the search to 16."""
    asked: list[list[int]] = []

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        asked.append([j.beam_size for j in jobs])
        return [plan(OWN.behaviors, OWN.path, OWN.score, NEAR)]

    prefer_landmark_goals([PlanJob(FINE, "O-4", OPPOSITE)], [OWN], replan,
                          LandmarkGoals({}), BehavioralGraph)
    assert asked == [[BEAM], [COUNTED_BEAM]]


def test_with_no_door_across_from_the_landmark_the_plan_is_the_models() -> None:
    """A vase by office 2's door and nothing opening across from it: the plan is not
    drawn to office 2, the room by the vase, as a door *by* it would be."""
    vase = Landmark(type="vase", side="left")
    only = FINE.model_copy(update={"edges": [e.model_copy(update={"landmarks": [vase] if (
        e.source, e.behavior, e.target) == ("C-0@3:E", "iol", "O-2") else []})
        for e in FINE.edges]})
    text = "Leave office 0 to the left. Enter the room across from the vase."
    own = plan(["ool", "cf", "ior"], ["O-0", "C-0@0:E", "C-0@1:E", "O-5"], -0.5)
    by_vase = plan(["ool", "cf", "cf", "cf", "iol"],
                   ["O-0", "C-0@0:E", "C-0@1:E", "C-0@2:E", "C-0@3:E", "O-2"], -0.9)
    out = prefer_landmark_goals([PlanJob(only, "O-0", text)], [own],
                                lambda jobs: [plan(own.behaviors, own.path, own.score, by_vase)],
                                LandmarkGoals({}), BehavioralGraph)
    assert out[0] is own
    by = prefer_landmark_goals([PlanJob(only, "O-0", text.replace("across from", "by"))],
                               [own], lambda jobs: [plan(own.behaviors, own.path, own.score,
                                                         by_vase)],
                               LandmarkGoals({}), BehavioralGraph)
    assert by[0].goal == "O-2"


def test_the_fine_default_plans_to_the_door_across_from_the_landmark() -> None:
    """End to end with the committed fine default, on an item of
    tests/landmarks/landmarks-across.jsonl: its own plan misses the door across from the
    printer, the served one enters it and says why."""
    from app.translator.api import Translator
    from app.translator.store.files import resolve_model_dir

    folder = resolve_model_dir(MAPS.parent / "model_store" / "default-fine")
    own = Translator.load(folder, landmark_goals=False).plan(FINE, "O-4", OPPOSITE)
    served = Translator.load(folder).plan(FINE, "O-4", OPPOSITE)
    assert own.goal != "O-3"
    assert served.path == ACROSS.path and served.behaviors == ACROSS.behaviors
    assert "landmark_goals" in served.held
    assert any("the map marks a printer across from it" in w for w in served.warnings)
