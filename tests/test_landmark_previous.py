"""A landmark named in the sentence before the last ("Walk past the bookshelf. Take the
next door on your right."): the passage read, when the map's marks are asked, and the
served plan (app/translator/landmark_marks.py, app/translator/landmark_goals.py)."""

from __future__ import annotations

from landmark_plans import FINE, MAPS, plan

from app.graph.behavioral import BehavioralGraph
from app.maps import load_map
from app.translator.landmark_goals import (
    BEAM,
    LandmarkGoals,
    asked,
    landmark_words,
    marks_asked,
    prefer_landmark_goals,
)
from app.translator.landmark_marks import marked_words, passage, reading
from app.translator.plans import PlanJob, PlanResult

TEXT = "Leave office 1 to the left and walk past the bookshelf. Take the next door on your right."
# heading east from office 1: the bathroom's door on the right before the bookshelf, office
# 6's the next on the right after it
OWN = plan(["ool", "cf", "cf", "cf", "ior"],
           ["O-1", "C-0@1:E", "C-0@2:E", "C-0@3:E", "C-0@4:E", "B-0"], -0.4)
COUNTED = plan(["ool", "cf", "cf", "cf", "cf", "cf", "ior"],
               ["O-1", "C-0@1:E", "C-0@2:E", "C-0@3:E", "C-0@4:E", "C-0@5:E", "C-0@6:E", "O-6"],
               -2.0)


def test_the_passage_is_the_last_sentence_with_the_one_before_where_that_names_the_landmark(
        ) -> None:
    assert passage(TEXT) == ("Leave office 1 to the left and walk past the bookshelf, Take "
                             "the next door on your right")
    said = reading(TEXT)
    assert (said.count, said.side, said.order) == (1, "right", "after")
    assert marked_words(TEXT) == {"bookshelf"} and landmark_words(TEXT) == frozenset()
    # the side the last sentence says is the door's, whatever the one before said
    turned = "Turn right and walk past the bookshelf. Take the door on your left after it."
    assert reading(turned).side == "left" and reading(turned).order == "after"
    before = "Go along the hall. There is a sofa ahead. Take the door on your left just before it."
    assert reading(before).order == "before" and marked_words(before) == {"sofa"}
    # the last sentence's own landmark, a turn between the two, or one sentence: as it was
    for text in ("Pass the vase. Take the door after the printer.",
                 "Pass the vase and turn left. Take the next door on your right.",
                 "Pass the vase. Turn left and take the next door on your right.",
                 "Take the next door on your right past the vase."):
        assert marked_words(text) == landmark_words(text), text


def test_only_the_maps_marks_are_asked_about_the_sentence_before() -> None:
    job = PlanJob(FINE, "O-1", TEXT)
    assert marks_asked(job) and not asked(job)  # the table keys by the last sentence
    assert not marks_asked(PlanJob(FINE, "O-1", TEXT.replace("next door on your right",
                                                             "office 6")))  # a room named
    assert not marks_asked(PlanJob(FINE, "O-1", TEXT.replace("bookshelf", "sink")))  # unmarked
    bare = FINE.model_copy(update={"edges": [e.model_copy(update={"landmarks": []})
                                             for e in FINE.edges]})
    assert not marks_asked(PlanJob(bare, "O-1", TEXT))  # a map that marks none, as the data's
    place = load_map(MAPS / "office-floor.json")  # one node a corridor: no step passes a mark
    assert not marks_asked(PlanJob(place, "O-1", TEXT))


def test_the_plan_is_held_to_the_door_counted_from_the_landmark_before() -> None:
    asked_for: list[list[int]] = []

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        asked_for.append([j.beam_size for j in jobs])
        return [plan(OWN.behaviors, OWN.path, OWN.score, COUNTED)]

    out = prefer_landmark_goals([PlanJob(FINE, "O-1", TEXT)], [OWN], replan,
                                LandmarkGoals({}), BehavioralGraph)
    assert asked_for == [[BEAM]]
    assert out[0].path == COUNTED.path and out[0].held == ("landmark_goals",)
    assert out[0].warnings == ["ends in O-6: it is the first door on the right after a "
                               "bookshelf the map marks; the model's likeliest plan ended in "
                               "B-0"]
    bare = FINE.model_copy(update={"edges": [e.model_copy(update={"landmarks": []})
                                             for e in FINE.edges]})
    same = prefer_landmark_goals([PlanJob(bare, "O-1", TEXT)], [OWN], replan,
                                 LandmarkGoals({}), BehavioralGraph)
    assert same[0] is OWN and asked_for == [[BEAM]]  # nothing asked: no search again


def test_the_fine_default_plans_past_the_landmark_of_the_sentence_before() -> None:
    """End to end with the committed fine default, on an item of
    tests/landmarks/landmarks-previous.jsonl."""
    from app.translator.api import Translator
    from app.translator.store.files import resolve_model_dir

    folder = resolve_model_dir(MAPS.parent / "model_store" / "default-fine")
    own = Translator.load(folder, landmark_goals=False).plan(FINE, "O-1", TEXT)
    served = Translator.load(folder).plan(FINE, "O-1", TEXT)
    assert own.goal != "O-6"
    assert served.path == COUNTED.path and "landmark_goals" in served.held
