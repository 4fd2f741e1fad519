"""Named goals: a plan ends in the room the instruction's last sentence names, when a beam
of the model allows it."""

from __future__ import annotations

from pathlib import Path

import pytest
from translator_fixture import fixture_map, save_tiny

from app.translator.api import PlanJob, Translator
from app.translator.goals import (
    RERANK_BEAM,
    honour_named_goals,
    last_sentence,
    named_goal,
)
from app.translator.plans import PlanResult

NODES = {"O-1", "O-2", "O-3", "R-1", "K-1"}


def test_only_the_last_sentence_names_the_goal() -> None:
    assert named_goal("Walk past office 2. Enter the kitchen on your left.", NODES) is None
    assert named_goal("Walk past office 2. Enter office 3 on your left.", NODES) == "O-3"
    assert named_goal("Leave! Room-1 is the first door", NODES) == "R-1"
    assert named_goal("Enter office 9 on the left.", NODES) is None  # not on the map
    assert last_sentence("one; two.  ") == "two"


def _result(goal: str, score: float, *alternatives: PlanResult) -> PlanResult:
    return PlanResult(behaviors=["oor", "iol"], path=["O-1", "C-1", goal], goal=goal,
                      score=score, triplets=[], attention=[], alternatives=list(alternatives),
                      warnings=["w"])


def _job(text: str, beam: int = 1) -> PlanJob:
    return PlanJob(fixture_map(), "O-1", text, beam)


def test_a_missed_named_room_takes_the_likeliest_beam_plan_ending_there() -> None:
    asked: list[list[PlanJob]] = []

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        asked.append(jobs)
        return [_result("O-2", -0.1, _result("R-1", -2.0), _result("O-3", -3.0),
                        _result("O-3", -4.0))]

    jobs = [_job("go right. enter office 3"), _job("go right and enter office 2"),
            _job("go right")]
    plain = [_result("O-2", -0.1), _result("O-2", -0.2), _result("R-1", -0.3)]
    out = honour_named_goals(jobs, plain, replan)
    assert [len(a) for a in asked] == [1] and asked[0][0].beam_size == RERANK_BEAM
    assert out[0].goal == "O-3" and out[0].score == -3.0 and out[0].alternatives == []
    assert out[0].warnings[0] == "w" and "O-3" in out[0].warnings[1]
    assert out[1:] == plain[1:]  # already in the named room; no room named


def test_the_plan_stands_when_no_beam_plan_ends_in_the_named_room() -> None:
    out = honour_named_goals([_job("enter office 3")], [_result("O-2", -0.1)],
                             lambda jobs: [_result("O-2", -0.1, _result("R-1", -1.0))])
    assert out[0].goal == "O-2" and out[0].warnings == ["w"]


def test_a_wide_beam_is_searched_in_its_own_alternatives() -> None:
    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        raise AssertionError("a beam of its own needs no second search")

    first = _result("O-2", -0.1, _result("O-3", -1.0), _result("R-1", -2.0))
    out = honour_named_goals([_job("enter office 3", beam=RERANK_BEAM)], [first], replan)
    assert out[0].goal == "O-3"
    assert [a.goal for a in out[0].alternatives] == ["O-2", "R-1"]


# With the tiny untrained model's weights (seed 0): from O-1 the fourth plan of the beam
# ends in office 3, and no plan of it ends in office 2; the kitchen is not named by number.
@pytest.mark.parametrize(("text", "replaced"), [
    ("exit to the left. office 3 is on your right", True),
    ("exit to the left. office 2 is on your right", False),
    ("leave and go into the kitchen on the left", False)])
def test_the_translator_ends_where_its_beam_can_reach_the_named_room(
        tmp_path: Path, text: str, replaced: bool) -> None:
    folder = save_tiny(tmp_path, "edge-pointer")
    plain, named = Translator.load(folder, named_goals=False), Translator.load(folder)
    navmap = fixture_map()
    goal = named_goal(text, {n.id for n in navmap.nodes})
    greedy = plain.plan(navmap, "O-1", text)
    wide = plain.plan(navmap, "O-1", text, beam_size=RERANK_BEAM)
    reachable = [c for c in (wide, *wide.alternatives) if c.goal == goal]
    got = named.plan(navmap, "O-1", text)
    assert greedy.goal != goal and bool(reachable) is replaced
    if replaced:
        assert (got.behaviors, got.path) == (reachable[0].behaviors, reachable[0].path)
        assert got.goal == goal and got.warnings[-1].startswith(f"ends in {goal}")
    else:
        assert (got.behaviors, got.path, got.warnings) == (
            greedy.behaviors, greedy.path, greedy.warnings)
