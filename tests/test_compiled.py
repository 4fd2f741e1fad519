"""The compiled engine: the edge pointer's stages exported to ONNX Runtime plan as eager torch."""

from __future__ import annotations

from pathlib import Path

import pytest
from translator_fixture import fixture_data, same_plans, save_tiny

from app.translator.api import Translator
from app.translator.errors import ModelStoreError
from app.translator.plans import PlanJob

# cf runs with the route memory (the default's kind), cf runs alone, and plain edges.
VARIANTS = [("edge-pointer-routes", {}), ("edge-pointer", {}),
            ("edge-pointer", {"cf_runs": False})]


@pytest.mark.parametrize(("row", "changes"), VARIANTS)
def test_compiled_stages_plan_as_eager_torch(tmp_path: Path, row: str,
                                             changes: dict[str, object]) -> None:
    folder = save_tiny(tmp_path, row, **changes)
    eager, compiled = Translator.load(folder), Translator.load(folder, compiled=True)
    assert (eager.engine, compiled.engine) == ("torch", "onnx")
    examples, maps = fixture_data()
    for ex in examples:
        for beam in (1, 3):
            same_plans(compiled.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam),
                       eager.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam))


def test_compiled_batches_plan_as_eager_torch(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "edge-pointer-routes")
    eager, compiled = Translator.load(folder), Translator.load(folder, compiled=True)
    examples, maps = fixture_data()
    requests = [(maps[ex.map_id], ex.start, ex.instruction) for ex in examples]
    jobs = [PlanJob(m, s, i) for m, s, i in requests]
    for a, b in zip(compiled.plan_batch(jobs), eager.plan_batch(jobs), strict=True):
        same_plans(a, b)
    compiled.clear_cache()  # cold: the graph encodings come from the compiled stage too
    same_plans(compiled.plan(*requests[0]), eager.plan(*requests[0]))


def test_a_behavior_decoder_is_not_compiled(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "ours-mask")
    with pytest.raises(ModelStoreError, match="only edge pointers run compiled"):
        Translator.load(folder, compiled=True)
