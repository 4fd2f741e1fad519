"""A pair of translators: each request goes to the model of its map's kind."""

from __future__ import annotations

from pathlib import Path

from map_factory import fine_grained_doc, navmap
from translator_fixture import fixture_map, same_plans, save_tiny

from app.graph.behavioral import BehavioralGraph, PlanError
from app.maps.schema import Route
from app.maps.validate import load_map
from app.refine.orient import refine_layout
from app.translator.api import Translator
from app.translator.landmark_goals import route_goals
from app.translator.pair import LAYOUT_NOTE, TranslatorPair, layout_twin
from app.translator.plans import PlanJob, PlanResult

MAPS = Path(__file__).resolve().parents[1] / "maps"


def test_each_map_kind_goes_to_its_own_model(tmp_path: Path) -> None:
    place = Translator.load(save_tiny(tmp_path, "edge-pointer-routes"))
    fine = Translator.load(save_tiny(tmp_path, "edge-pointer", seed=1, cf_runs=False))
    pair = TranslatorPair(place, fine)
    place_map, fine_map = fixture_map(), navmap(fine_grained_doc())
    assert pair.for_map(place_map) is place and pair.for_map(fine_map) is fine
    assert (pair.name, pair.version) == (place.name, place.version)
    jobs = [PlanJob(fine_map, "O-1", "go out and enter the room"),
            PlanJob(place_map, "O-1", "exit left"),
            PlanJob(fine_map, "C-1:1:E", "walk on")]
    answers = pair.plan_batch(jobs)
    for job, answer in zip(jobs, answers, strict=True):
        alone = pair.for_map(job.map).plan(job.map, job.start, job.instruction)
        same_plans(answer, alone)
        assert answer.path[0] == job.start
        model = pair.for_map(job.map)
        assert answer.model == alone.model == f"{model.name}@{model.version}"
    assert f"{place.name}@{place.version}" != f"{fine.name}@{fine.version}"


def test_a_map_drawn_to_scale_is_planned_on_its_layout_twin(tmp_path: Path) -> None:
    place = Translator.load(save_tiny(tmp_path, "edge-pointer-routes"))
    fine = Translator.load(save_tiny(tmp_path, "edge-pointer", seed=1, cf_runs=False))
    pair = TranslatorPair(place, fine, layout_twins=True)
    floor = load_map(MAPS / "office-floor.json")
    twin = refine_layout(floor).map
    text = "leave to the right and enter the second office on the left"
    got = pair.plan(floor, "O-1", text)
    on_twin = fine.plan(twin, "O-1", text)
    graph, fine_graph = BehavioralGraph(floor), BehavioralGraph(twin)
    projected = [fine_graph.place(n) for n in on_twin.path]
    try:
        graph.execute("O-1", list(zip(on_twin.behaviors, projected[1:], strict=True)))
    except PlanError:  # the twin's plan does not run on the place-level map: the place model's
        same_plans(got, place.plan(floor, "O-1", text))
    else:
        assert got.behaviors == on_twin.behaviors and got.path == projected
        assert got.goal == projected[-1] and LAYOUT_NOTE in got.warnings
        assert got.model == f"{fine.name}@{fine.version}"  # the answer names its planner
        assert got.triplets == on_twin.triplets  # the attention is over the twin's triplets
    # a corridor start (no such node on the twin), a map without x/y, or twins off: place's
    same_plans(pair.plan(floor, "C-0", text), place.plan(floor, "C-0", text))
    bare = fixture_map()
    same_plans(pair.plan(bare, "O-1", text), place.plan(bare, "O-1", text))
    off = TranslatorPair(place, fine)
    same_plans(off.plan(floor, "O-1", text), place.plan(floor, "O-1", text))


def test_a_twin_plan_that_cannot_run_on_the_place_level_map_falls_back(tmp_path: Path) -> None:
    place = Translator.load(save_tiny(tmp_path, "edge-pointer-routes"))
    fine = Translator.load(save_tiny(tmp_path, "edge-pointer", seed=1, cf_runs=False))
    pair = TranslatorPair(place, fine, layout_twins=True)
    floor = load_map(MAPS / "office-floor.json")
    twin = layout_twin(floor)
    assert twin is not None and layout_twin(fixture_map()) is None  # the fixture has no x/y
    assert ("K-0", "oio", "O-0") in {(e.source, e.behavior, e.target) for e in twin.edges}
    assert not any(e.behavior == "oio" for e in floor.edges)  # facing doors: oio on the twin
    across = PlanResult(["oio"], ["K-0", "O-0"], "O-0", 0.0, [], [])
    job = PlanJob(floor, "K-0", "cross to office 0")
    cached = pair.twin(floor)
    assert cached is not None and cached.map == twin
    got = pair._on_place_map(job, across, cached)
    same_plans(got, place.plan(floor, "K-0", "cross to office 0"))


def test_a_twin_carries_the_maps_described_routes_lifted_onto_its_nodes() -> None:
    floor = load_map(MAPS / "office-floor.json")
    words = "go out left, one door on. the door past the vase on your right"
    described = floor.model_copy(update={"routes": [
        Route(plan="O-1 ool C-0 cf C-0 ior O-5", instruction=words),
        Route(plan="C-0 ior O-5", instruction=words),  # a corridor start: no twin node
        Route(plan="O-1 ool C-0 cf C-0 ior O-5")]})  # no words: only its counts matter
    twin = layout_twin(described)
    assert twin is not None and twin.routes == [
        Route(plan="O-1 ool C-0@1:E cf C-0@2:E ior O-5", instruction=words)]
    assert route_goals(twin) == {"vase": {"O-5": 1}}
    assert (layout_twin(floor) or floor).routes is None
