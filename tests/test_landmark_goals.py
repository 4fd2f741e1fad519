"""Landmark goals: where the training instructions that mention a landmark ended, per map,
and the served plans that prefer those places."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from pydantic import ValidationError
from translator_fixture import (
    fixture_examples,
    fixture_map,
    resum,
    save_tiny,
    write_fixture_dataset,
)
from typer.testing import CliRunner

from app.cli import app
from app.data.dataset import Example, format_answer
from app.data.driven import split_for_routes
from app.graph.behavioral import BehavioralGraph, Step
from app.maps import NavMap
from app.maps.schema import MAX_INSTRUCTION_CHARS, Route
from app.translator.api import PlanJob, Translator
from app.translator.errors import ModelStoreError
from app.translator.landmark_goals import (
    BEAM,
    FILE,
    LandmarkGoals,
    asked,
    landmark_words,
    prefer_landmark_goals,
    route_goals,
)
from app.translator.models.mapkeys import map_key
from app.translator.plans import PlanResult
from app.translator.store.folder import load_model, repack_model

VASE = "leave office 1 to the right. enter the door just past the vase"


def _key(navmap: NavMap | None = None) -> int:
    return map_key(BehavioralGraph(navmap or fixture_map()))


def _example(i: int, text: str, goal: str) -> Example:
    return Example("train", i, "two-halls", "O-1", text, (Step("oor", "C-1"), Step("iol", goal)))


def test_landmark_words_are_the_last_sentences_types_singular() -> None:
    assert landmark_words("Pass the sofa. Enter the door after two Vases and a T.V") == {
        "vase", "tv"}
    assert landmark_words("Pass the sofa. Enter office 3.") == frozenset()
    assert landmark_words("walk past the bookshelf and the shoes") == {"bookshelf", "shoe"}


def test_asked_only_when_the_last_sentence_names_no_room_to_end_in() -> None:
    navmap = fixture_map()
    assert asked(PlanJob(navmap, "O-1", VASE))  # "leave office 1": a room left, not a goal
    assert not asked(PlanJob(navmap, "O-1", "pass the vase and enter office 3"))
    assert not asked(PlanJob(navmap, "O-1", "pass the vase. enter the kitchen"))  # its one
    assert not asked(PlanJob(navmap, "O-1", "go right and enter the second door"))


def test_learn_counts_goal_places_by_map_and_word() -> None:
    navmap = fixture_map()
    examples = [_example(0, VASE, "O-2"), _example(1, "past the vase, the door on the left",
                                                   "O-3"),
                _example(2, "at the vase enter office 3", "O-3"),  # names its goal: skipped
                _example(3, "go on. the door after the sofa and the vase", "O-2")]
    goals = LandmarkGoals.learn(examples, {navmap.id: navmap})
    assert goals.counts == {_key(): {"vase": {"O-2": 2, "O-3": 1}, "sofa": {"O-2": 1}}}
    assert goals.votes(_key(), {"vase", "sofa"}) == {"O-2": 3, "O-3": 1}
    other = NavMap.model_validate({**navmap.model_dump(exclude_none=True), "id": "x",
                                   "edges": navmap.model_dump()["edges"][:-1]})
    assert goals.votes(_key(other), {"vase"}) == {}  # another structure, another key
    doc = navmap.model_dump(exclude_none=True)
    doc["edges"][0]["landmarks"] = [{"type": "vase", "side": "left"}]
    marked = NavMap.model_validate(doc)  # the same structure with a landmark marked on it
    assert marked.edges[0].attr_token() != navmap.edges[0].attr_token()
    assert _key(marked) == _key() and goals.votes(_key(marked), {"vase"}) == {"O-2": 2, "O-3": 1}


def test_log_prior_smooths_over_the_places_seen_and_one_for_the_rest() -> None:
    goals = LandmarkGoals({}, weight=2.0, smoothing=0.5)
    votes = goals.votes(1, ()) + LandmarkGoals({1: {"vase": {"O-2": 3, "O-3": 1}}}).votes(
        1, {"vase"})
    total = 4 + 0.5 * 3
    assert goals.log_prior(votes, "O-2") == pytest.approx(math.log(3.5 / total))
    assert goals.log_prior(votes, "R-1") == pytest.approx(math.log(0.5 / total))


def test_the_table_round_trips_and_bad_tables_are_named() -> None:
    goals = LandmarkGoals({5: {"vase": {"O-2": 2}}}, weight=3.0, smoothing=0.1)
    assert LandmarkGoals.from_dict(json.loads(json.dumps(goals.to_dict()))) == goals
    doc = goals.to_dict()
    for bad, message in (({**doc, "weight": 0}, "weight must be a positive number"),
                         ({**doc, "smoothing": "a"}, "smoothing must be a positive number"),
                         ({**doc, "maps": {"x": {}}}, "'x' is not a map key"),
                         ({**doc, "maps": {"5": {"vase": {"O-2": -1}}}},
                          r"maps.5.vase: expected place -> positive count"),
                         ([], "expected an object")):
        with pytest.raises(ValueError, match=message):
            LandmarkGoals.from_dict(bad)


def _plan(goal: str, score: float, *alternatives: PlanResult) -> PlanResult:
    return PlanResult(behaviors=["oor", "iol"], path=["O-1", "C-1", goal], goal=goal,
                      score=score, triplets=[], attention=[], alternatives=list(alternatives),
                      warnings=["w"])


def test_a_plan_gives_way_to_the_beam_plan_the_prior_favours() -> None:
    navmap = fixture_map()
    goals = LandmarkGoals({_key(): {"vase": {"O-3": 6, "O-2": 1}}})
    asked_jobs: list[list[PlanJob]] = []

    def replan(jobs: list[PlanJob]) -> list[PlanResult]:
        asked_jobs.append(jobs)
        return [_plan("O-2", -0.2, _plan("O-3", -0.9), _plan("R-1", -0.3)) for _ in jobs]

    jobs = [PlanJob(navmap, "O-1", VASE), PlanJob(navmap, "O-1", "go right, enter office 2"),
            PlanJob(navmap, "O-1", "go right. the door after the sofa")]
    plain = [_plan("O-2", -0.2), _plan("O-2", -0.2), _plan("O-2", -0.2)]
    out = prefer_landmark_goals(jobs, plain, replan, goals, BehavioralGraph)
    assert [[j.beam_size for j in js] for js in asked_jobs] == [[BEAM]]  # only the vase
    assert out[0].goal == "O-3" and out[0].alternatives == []
    assert out[0].warnings == ["w", "ends in O-3: of the instructions known on this map "
                                    "whose last sentence mentions a vase, 6 of 7 ended there;"
                                    " the model's likeliest plan ended in O-2"]
    assert out[0].held == ("landmark_goals",)
    assert out[1] is plain[1] and out[2] is plain[2]
    wide = [_plan("O-2", -0.2, _plan("O-3", -0.9))]  # a beam of its own: not searched again
    held = prefer_landmark_goals([replace(jobs[0], beam_size=BEAM)], wide, replan, goals,
                                 BehavioralGraph)
    assert held[0].goal == "O-3" and len(asked_jobs) == 1
    assert [a.goal for a in held[0].alternatives] == ["O-2"]  # the beam keeps its size
    at_top = [_plan("O-3", -0.5)]  # already where the words ended most often: kept
    assert prefer_landmark_goals(jobs[:1], at_top, replan, goals, BehavioralGraph)[0] is \
        at_top[0] and len(asked_jobs) == 1
    weak = LandmarkGoals(goals.counts, weight=0.1)
    assert prefer_landmark_goals(jobs[:1], plain[:1], replan, weak, BehavioralGraph)[0] is \
        plain[0]  # a light prior does not outweigh the model


def test_a_plan_held_to_a_room_named_on_the_way_stays_held() -> None:
    navmap = fixture_map()
    goals = LandmarkGoals({_key(): {"vase": {"O-3": 9}}}, weight=50.0)
    held = PlanResult(behaviors=["oor", "lt", "ior", "oor", "iol"],
                      path=["O-1", "C-1", "C-2", "R-1", "C-2", "O-2"],
                      goal="O-2", score=-1.0, triplets=[], attention=[])
    text = "leave office 1 and stop at room 1. then the door past the vase"
    beam = _plan("O-3", -0.1, held)  # ends where the vase is, but skips room 1
    out = prefer_landmark_goals([PlanJob(navmap, "O-1", text)], [held],
                                lambda jobs: [beam], goals, BehavioralGraph)
    assert out[0] is held


@pytest.fixture()
def tiny_folder(tmp_path: Path) -> Path:
    return save_tiny(tmp_path, "edge-pointer-fine")


def test_a_folders_landmark_goals_load_and_change_its_version(tiny_folder: Path,
                                                              tmp_path: Path) -> None:
    goals = LandmarkGoals({_key(): {"vase": {"O-3": 4}}})
    out = repack_model(tiny_folder, tmp_path / "with", landmark_goals=goals,
                       learned={"split": "train"})
    stored = load_model(out)[2]
    before = load_model(tiny_folder)[2]
    assert stored.landmark_goals == goals and before.landmark_goals is None
    assert stored.version != before.version
    assert stored.metrics["landmark_goals"] == {"split": "train",
                                                "figures_measured_on": before.version}
    card = (out / "MODEL_CARD.md").read_text()
    assert card.endswith(f"- Landmark goals: 1 maps, 1 (map, word) pairs in {FILE}, weight 2, "
                         "smoothing 0.25 (app/translator/landmark_goals.py).\n")
    kept = repack_model(out, tmp_path / "int8", "int8")
    assert load_model(kept)[2].landmark_goals == goals  # repacking keeps them
    assert (kept / "MODEL_CARD.md").read_text().count("- Landmark goals:") == 1
    dropped = repack_model(out, tmp_path / "without", landmark_goals=None)
    assert not (dropped / FILE).exists() and load_model(dropped)[2].version == before.version
    assert "landmark_goals" not in load_model(dropped)[2].metrics
    assert "Landmark goals" not in (dropped / "MODEL_CARD.md").read_text()


def test_a_broken_landmark_goals_file_is_named(tiny_folder: Path, tmp_path: Path) -> None:
    out = repack_model(tiny_folder, tmp_path / "with",
                       landmark_goals=LandmarkGoals({1: {"vase": {"O-3": 4}}}))
    (out / FILE).write_text('{"maps": {}, "weight": -1, "smoothing": 1}')
    with pytest.raises(ModelStoreError, match=f"{FILE} is corrupted"):
        load_model(out)
    resum(out)
    with pytest.raises(ModelStoreError, match=f"{FILE}: weight must be a positive number"):
        load_model(out)
    sums = (out / "SHA256SUMS").read_text().splitlines()
    (out / "SHA256SUMS").write_text("".join(f"{s}\n" for s in sums if FILE not in s))
    with pytest.raises(ModelStoreError, match=f"has no checksum for {FILE}"):
        load_model(out)
    resum(out)
    (out / FILE).unlink()
    with pytest.raises(ModelStoreError, match=f"lacks {FILE}"):
        load_model(out)


def test_the_translator_serves_the_beam_plan_the_prior_favours(tiny_folder: Path,
                                                               tmp_path: Path) -> None:
    navmap = fixture_map()
    plain = Translator.load(tiny_folder)
    beam = plain.plan(navmap, "O-1", VASE, beam_size=BEAM)
    greedy = plain.plan(navmap, "O-1", VASE)
    candidates = [greedy, beam, *beam.alternatives]
    graph = BehavioralGraph(navmap)
    # the prior favours the place of the beam's least likely plan, heavily
    target = graph.place(candidates[-1].goal)
    goals = LandmarkGoals({_key(): {"vase": {target: 50}}}, weight=20.0)
    folder = repack_model(tiny_folder, tmp_path / "with", landmark_goals=goals)
    served = Translator.load(folder).plan(navmap, "O-1", VASE)
    assert graph.place(served.goal) == target
    want = max(candidates, key=lambda c: c.score + goals.weight * goals.log_prior(
        goals.votes(_key(), {"vase"}), graph.place(c.goal)))
    assert served.path == want.path
    off = Translator.load(folder, landmark_goals=False).plan(navmap, "O-1", VASE)
    assert off.path == greedy.path
    elsewhere = navmap.model_copy(update={"id": "elsewhere"})  # same structure, same key
    assert Translator.load(folder).plan(elsewhere, "O-1", VASE).path == served.path


def test_landmark_goals_command(tiny_folder: Path, tmp_path: Path) -> None:
    data = write_fixture_dataset(tmp_path / "data")
    runner = CliRunner()
    out = tmp_path / "learned"
    result = runner.invoke(app, ["landmark-goals", "--model", str(tiny_folder), "--data",
                                 str(data), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}: landmark goals of 1 maps" in result.output
    examples = fixture_examples()
    vase = [e for e in examples if "vase" in e.instruction]
    stored = load_model(out)[2]
    assert stored.landmark_goals is not None
    assert stored.landmark_goals.votes(_key(), {"vase"}) == {
        BehavioralGraph(fixture_map()).place(e.goal): 1 for e in vase}
    assert stored.metrics["landmark_goals"]["examples"] == len(examples)
    assert load_model(tiny_folder)[2].landmark_goals is None  # the source untouched
    dropped = runner.invoke(app, ["landmark-goals", "--model", str(out), "--drop"])
    assert dropped.exit_code == 0 and not (out / FILE).exists()
    bad = runner.invoke(app, ["landmark-goals", "--model", str(out), "--weight", "0"])
    assert bad.exit_code == 2 and "must be positive" in bad.output
    missing = runner.invoke(app, ["landmark-goals", "--model", str(out), "--data",
                                  str(tmp_path / "nope")])
    assert missing.exit_code == 1 and "error:" in missing.output


def test_the_committed_fine_default_carries_the_training_splits_landmark_goals() -> None:
    stored = load_model(Path(__file__).resolve().parents[1] / "model_store" / "default-fine")[2]
    assert stored.landmark_goals is not None and len(stored.landmark_goals.counts) >= 80
    assert stored.metrics["landmark_goals"]["split"] == "train"


def _described(navmap: NavMap, *routes: tuple[str, str | None]) -> NavMap:
    return navmap.model_copy(update={"routes": [Route(plan=p, instruction=t)
                                                for p, t in routes]})


def test_a_maps_described_routes_count_like_training_instructions() -> None:
    navmap = _described(fixture_map(), ("O-1 oor C-1 iol O-2", VASE),
                        ("O-1 oor C-1 cf C-1 iol O-3", "walk on. the door past the vase"),
                        ("O-1 oor C-1 iol O-3", None),  # no words: a driven route only
                        ("O-1 oor C-1 iol O-3", "at the vase, enter office 3"))  # names it
    assert route_goals(navmap) == {"vase": {"O-2": 1, "O-3": 1}}
    assert route_goals(fixture_map()) == {}


def test_a_folder_without_a_table_serves_from_the_maps_described_routes(
        tiny_folder: Path) -> None:
    navmap = fixture_map()
    plain = Translator.load(tiny_folder)
    assert plain.stored.landmark_goals is None
    greedy = plain.plan(navmap, "O-1", VASE)
    beam = plain.plan(navmap, "O-1", VASE, beam_size=BEAM)
    other = next(c for c in (beam, *beam.alternatives) if c.goal != greedy.goal)
    graph = BehavioralGraph(navmap)
    route = " ".join([other.path[0], *(f"{b} {n}" for b, n in zip(other.behaviors,
                                                                  other.path[1:], strict=True))])
    described = _described(navmap, *[(route, VASE)] * 400)  # enough to outweigh the model
    served = plain.plan(described, "O-1", VASE)
    assert graph.place(served.goal) == graph.place(other.goal) != graph.place(greedy.goal)
    assert any("instructions known on this map" in w for w in served.warnings)
    driven_only = _described(navmap, *[(route, None)] * 30)
    assert plain.plan(driven_only, "O-1", VASE).path == greedy.path
    off = Translator.load(tiny_folder, landmark_goals=False)
    assert off.plan(described, "O-1", VASE).path == greedy.path


def test_a_routes_instruction_is_bounded_and_named() -> None:
    doc = {**fixture_map().model_dump(exclude_none=True),
           "routes": [{"plan": "O-1 oor C-1", "instruction": "x" * (MAX_INSTRUCTION_CHARS + 1)}]}
    with pytest.raises(ValidationError, match=r"routes\.0\.instruction"):
        NavMap.model_validate(doc)


def test_described_halves_carry_their_instructions() -> None:
    examples = fixture_examples()
    navmap = fixture_map()
    scored, given = split_for_routes(examples, {navmap.id: navmap}, per_map=2, described=True)
    routes = given[navmap.id].routes or []
    assert len(routes) == 2 and len(scored) == len(examples) - len(examples) // 2
    by_plan = {format_answer(e.start, e.plan): e.instruction for e in examples}
    assert all(r.instruction == by_plan[r.plan] for r in routes)
    _, bare = split_for_routes(examples, {navmap.id: navmap}, per_map=2)
    assert all(r.instruction is None for r in bare[navmap.id].routes or [])
