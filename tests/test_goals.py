"""Named goals: a plan ends in the room the instruction's last sentence names, when a beam
of the model allows it."""

from __future__ import annotations

from pathlib import Path

import pytest
from map_factory import fine_grained_doc
from translator_fixture import fixture_map, save_tiny

from app.maps import NavMap
from app.translator.api import PlanJob, Translator
from app.translator.goals import (
    FINE_RERANK_BEAMS,
    RERANK_BEAMS,
    Named,
    honour_named_goals,
    last_sentence,
    named_goal,
    named_visits,
    rerank_beams,
)
from app.translator.plans import PlanResult

NODES = {"O-1", "O-2", "O-3", "R-1", "K-1"}


def test_only_the_last_sentence_names_the_goal() -> None:
    assert named_goal("Walk past office 2. Enter the lounge on your left.", NODES) is None
    assert named_goal("Walk past office 2. Enter the kitchen on your left.", NODES) == "K-1"
    assert named_goal("Walk past the kitchen. Enter a room on your left.", NODES) is None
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
    assert [len(a) for a in asked] == [1] and asked[0][0].beam_size == RERANK_BEAMS[0]
    assert out[0].goal == "O-3" and out[0].score == -3.0 and out[0].alternatives == []
    assert out[0].warnings[0] == "w" and "O-3" in out[0].warnings[1]
    assert out[0].held == ("named_goals",) and plain[0].held == ()
    assert out[1:] == plain[1:]  # already in the named room; no room named


def test_the_plan_stands_when_no_beam_plan_ends_in_the_named_room() -> None:
    out = honour_named_goals([_job("enter office 3")], [_result("O-2", -0.1)],
                             lambda jobs: [_result("O-2", -0.1, _result("R-1", -1.0))])
    assert out[0].goal == "O-2" and out[0].warnings == [
        "w", "the instruction's last sentence names O-3, but no plan of a beam of "
        f"{RERANK_BEAMS[-1]} ends there: this plan, the model's likeliest, ends in O-2"]


def test_a_wide_beam_is_searched_in_its_own_alternatives() -> None:
    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        raise AssertionError("a beam of its own needs no second search")

    first = _result("O-2", -0.1, _result("O-3", -1.0), _result("R-1", -2.0))
    out = honour_named_goals([_job("enter office 3", beam=RERANK_BEAMS[-1])], [first], replan)
    assert out[0].goal == "O-3"
    assert [a.goal for a in out[0].alternatives] == ["O-2", "R-1"]


def test_the_rooms_named_on_the_way_leave_out_those_passed() -> None:
    nodes = {"O-1", "O-2", "O-3", "R-1", "R-2", "K-1"}
    assert named_visits("Exit office 1, stop at room 1 first, then go to office 3",
                        nodes) == ["O-1", "R-1", "O-3"]
    assert named_visits("walk past office 2, room 2 and office 3, into room 1",
                        nodes) == ["R-1"]  # a list after "past" is passed to its end
    assert named_visits("directly across from office 2 is office 3", nodes) == ["O-3"]
    assert named_visits("go straight across into room 1. Leave room 1 and enter office 9",
                        nodes) == ["R-1"]  # once for a room named twice; office 9 is not here
    assert named_visits("go into the kitchen, then exit the room into the lab", nodes) == [
        "K-1"]  # the map's one kitchen; "the room" is no name, and it has no lab


def _plan(path: list[str], score: float, *alternatives: PlanResult) -> PlanResult:
    return PlanResult(behaviors=["b"] * (len(path) - 1), path=path, goal=path[-1],
                      score=score, triplets=[], attention=[], alternatives=list(alternatives))


def test_a_plan_that_skips_a_named_stop_takes_the_likeliest_beam_plan_that_makes_it() -> None:
    text = "leave office 1, stop at room 1 first, then go into office 3"
    held = Named.of(_job(text))
    assert held == Named("O-3", ("O-1", "R-1", "O-3"))
    direct = _plan(["O-1", "C-1", "O-3"], -0.1)
    wrong_order = _plan(["O-1", "C-1", "O-3", "C-1", "R-1"], -1.0)  # ends elsewhere
    by_room = _plan(["O-1", "C-1", "R-1", "C-1", "O-3"], -2.0)
    out = honour_named_goals([_job(text)], [direct],
                             lambda jobs: [_plan(direct.path, -0.1, wrong_order, by_room)])
    assert out[0].path == by_room.path
    assert out[0].warnings == ["goes by way of R-1, as the instruction names; the model's "
                               "likeliest plan ended in O-3"]


def test_a_wider_beam_is_searched_only_for_the_names_a_narrower_one_could_not_meet() -> None:
    widths: list[int] = []
    text = "leave office 1, stop at room 1 first, then go into office 3"

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        widths.append(jobs[0].beam_size)
        ends_right = _plan(["O-1", "C-1", "O-3"], -0.5)
        if jobs[0].beam_size < RERANK_BEAMS[-1]:
            return [_plan(["O-1", "C-1", "O-2"], -0.1, ends_right)]
        return [_plan(["O-1", "C-1", "O-2"], -0.1, ends_right,
                      _plan(["O-1", "C-1", "R-1", "C-1", "O-3"], -3.0))]

    out = honour_named_goals([_job(text)], [_plan(["O-1", "C-1", "O-2"], -0.1)], replan)
    assert widths == list(RERANK_BEAMS) and out[0].path[2] == "R-1"
    assert rerank_beams(fixture_map()) == RERANK_BEAMS  # a place-level map
    # no beam makes the stop: the plan that at least ends in the named goal stands
    out = honour_named_goals([_job(text)], [_plan(["O-1", "C-1", "O-2"], -0.1)],
                             lambda jobs: [_plan(["O-1", "C-1", "O-2"], -0.1,
                                                 _plan(["O-1", "C-1", "O-3"], -0.5))])
    assert out[0].path == ["O-1", "C-1", "O-3"] and out[0].warnings[-1].startswith("ends in")
    # ... and a plan that already ends there stays the model's
    mine = _plan(["O-1", "C-1", "O-3"], -0.1)
    assert honour_named_goals([_job(text)], [mine], lambda jobs: [mine])[0] is mine


# With the tiny untrained model's weights (seed 0), from O-1: a beam of 4 has a plan that
# ends in office 2, only a beam of 16 one that ends in office 3, neither one that ends in
# room 1 or in the kitchen (the map's one kitchen, named by type alone).
@pytest.mark.parametrize(("text", "beam"), [
    ("exit to the left. office 2 is on your right", 4),
    ("exit to the left. office 3 is on your right", 16),
    ("exit to the left. room 1 is on your right", None),
    ("leave and go into the kitchen on the left", None)])
def test_the_translator_ends_where_its_beams_can_reach_the_named_room(
        tmp_path: Path, text: str, beam: int | None) -> None:
    folder = save_tiny(tmp_path, "edge-pointer")
    plain, named = Translator.load(folder, named_goals=False), Translator.load(folder)
    navmap = fixture_map()
    goal = named_goal(text, {n.id for n in navmap.nodes})
    greedy = plain.plan(navmap, "O-1", text)

    def ending_there(width: int) -> list[PlanResult]:
        wide = plain.plan(navmap, "O-1", text, beam_size=width)
        return [c for c in (wide, *wide.alternatives) if c.goal == goal]

    reached = {width: ending_there(width) for width in RERANK_BEAMS}
    assert greedy.goal != goal
    assert next((w for w in RERANK_BEAMS if reached[w]), None) == beam
    got = named.plan(navmap, "O-1", text)
    if beam is not None:
        assert (got.behaviors, got.path) == (reached[beam][0].behaviors,
                                             reached[beam][0].path)
        assert got.goal == goal and got.warnings[-1].startswith(f"ends in {goal}")
    else:  # the model's plan stands, saying that it misses the room named
        room = goal or "a kitchen"
        assert (got.behaviors, got.path, got.warnings) == (
            greedy.behaviors, greedy.path, [
                *greedy.warnings, f"the instruction's last sentence names {room}, but no "
                f"plan of a beam of {RERANK_BEAMS[-1]} ends there: this plan, the model's "
                f"likeliest, ends in {greedy.goal}"])


def _two_bathrooms() -> NavMap:
    rooms = [("O-1", "office"), ("B-1", "bathroom"), ("B-2", "bathroom"), ("O-2", "office")]
    return NavMap.model_validate({
        "id": "baths", "nodes": [{"id": "C-1", "type": "corridor"},
                                 *({"id": r, "type": t} for r, t in rooms)],
        "edges": [e for r, _ in rooms for e in (
            {"source": r, "behavior": "oor", "target": "C-1"},
            {"source": "C-1", "behavior": "iol", "target": r})]})


def test_a_type_the_map_has_several_rooms_of_holds_the_plan_to_one_of_them() -> None:
    navmap = _two_bathrooms()
    named = Named.of(PlanJob(navmap, "O-1", "Leave the office. Enter the bathroom."))
    assert named == Named(None, (), "B")
    assert named_goal("Leave the office. Enter the bathroom.",
                      {n.id for n in navmap.nodes}) is None  # the goal itself stays unknown
    model = _result("O-2", -0.1, _result("O-2", -0.5), _result("B-2", -1.5),
                    _result("B-1", -2.0))
    out = honour_named_goals([PlanJob(navmap, "O-1", "Enter the bathroom.", 4)], [model],
                             lambda jobs: [])
    assert out[0].goal == "B-2" and out[0].score == -1.5
    assert "ends in a bathroom" in out[0].warnings[-1]
    either = [_result("B-1", -0.1)]
    assert honour_named_goals([PlanJob(navmap, "O-1", "Enter the bathroom.")], either,
                              lambda jobs: []) == either  # already in one of them


def test_a_fine_map_is_searched_again_with_its_own_beams() -> None:
    fine = NavMap.model_validate(fine_grained_doc())
    assert rerank_beams(fine) == FINE_RERANK_BEAMS != RERANK_BEAMS
    widths: list[int] = []
    start = "C-1:0:E"
    missed = PlanResult(behaviors=[], path=[start], goal=start, score=-0.1, triplets=[],
                        attention=[])

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        widths.append(jobs[0].beam_size)
        return [missed]  # no beam reaches room 1

    job = PlanJob(fine, start, "walk on and enter room 1 on your left")
    (out,) = honour_named_goals([job], [missed], replan)
    assert out.path == missed.path and out.warnings == [
        "the instruction's last sentence names R-1, but no plan of a beam of "
        f"{FINE_RERANK_BEAMS[-1]} ends there: this plan, the model's likeliest, ends in {start}"]
    assert widths == list(FINE_RERANK_BEAMS)
