"""A pair of translators: each request goes to the model of its map's kind."""

from __future__ import annotations

from pathlib import Path

from map_factory import fine_grained_doc, navmap
from translator_fixture import fixture_map, same_plans, save_tiny

from app.translator.api import Translator
from app.translator.pair import TranslatorPair
from app.translator.plans import PlanJob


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
