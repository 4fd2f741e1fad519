"""The compiled engine: the edge pointer's stages exported to ONNX Runtime plan as eager torch."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import torch
from translator_fixture import fixture_data, same_plans, save_tiny, tiny_model

from app.translator.api import Translator
from app.translator.compiled import CompiledStages
from app.translator.config import TrainConfig
from app.translator.decoding.constraints import STOP, EdgeConstraint, RunConstraint
from app.translator.decoding.search import BeamRun, GreedyRun, State, beam_pick, select_state
from app.translator.errors import ModelStoreError
from app.translator.plans import PlanJob
from app.translator.store.folder import save_model

# cf runs with the route memory (the default's kind), cf runs alone, and plain edges.
VARIANTS = [("edge-pointer-routes", {}), ("edge-pointer", {}),
            ("edge-pointer", {"cf_runs": False}),
            ("edge-pointer", {"cf_runs": False, "edge_attention": "dot"})]  # the fine kind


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


class _Counting:
    """An ONNX Runtime session that counts its runs."""

    def __init__(self, session: Any, name: str, calls: Counter[str]):
        self.session, self.name, self.calls = session, name, calls

    def run(self, outputs: Any, feeds: dict[str, Any]) -> Any:
        self.calls[self.name] += 1
        return self.session.run(outputs, feeds)


def test_greedy_search_runs_one_compiled_run_for_a_few_steps(tmp_path: Path) -> None:
    model, fz, config = tiny_model("edge-pointer", cf_runs=False)
    model.stop[-1].bias.data.fill_(-30.0)  # it never stops by choice: plans outlast a run
    folder = save_model(tmp_path / "m", model, fz, config, TrainConfig(), name="m")
    compiled = Translator.load(folder, compiled=True, named_goals=False)
    stages = compiled.stages
    assert isinstance(stages, CompiledStages)
    calls: Counter[str] = Counter()
    stages.sessions = {n: _Counting(s, n, calls) for n, s in stages.sessions.items()}
    for pick in (stages.greedy_pick, stages.beam_pick):
        pick.session = stages.sessions[pick.kind.name]
    examples, maps = fixture_data()
    steps = [compiled.plan(maps[e.map_id], e.start, e.instruction).decode_steps
             for e in examples]
    k = stages.greedy_pick.steps
    assert k > 1 and max(steps) > k
    assert calls["pick"] == sum(-(-s // k) for s in steps) and calls["step"] == 0
    ex = examples[0]
    compiled.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=3)
    assert calls["beam_pick"] > 0 and calls["step"] == 0  # beams have their own whole step


def _first_step(tmp_path: Path, cf_runs: bool, rows: int
                ) -> tuple[CompiledStages, State, Any]:
    """A tiny compiled edge pointer's stages, and the first decoding state and constraint
    of ``rows`` fixture requests."""
    translator = Translator.load(save_tiny(tmp_path, "edge-pointer", cf_runs=cf_runs),
                                 compiled=True, named_goals=False)
    stages, model = translator.stages, translator.edge_model
    assert isinstance(stages, CompiledStages) and model is not None
    examples, maps = fixture_data()
    batch = translator.featurizer.batch([(maps[e.map_id], e.start, e.instruction)
                                         for e in examples[:rows]])
    encoded = stages.edge_states(*model.edge_inputs(batch, model.keep_memory(batch)))
    state = model.decoding_state(batch, stages.word_states(batch.words, batch.word_lengths),
                                 encoded, None)
    start = RunConstraint.start if cf_runs else EdgeConstraint.start
    return stages, state, start(batch.gt, batch.starts)


@pytest.mark.parametrize("cf_runs", [False, True])
def test_the_compiled_run_is_the_eager_run(tmp_path: Path, cf_runs: bool) -> None:
    stages, state, constraint = _first_step(tmp_path, cf_runs, 3)
    prev = torch.zeros(3, dtype=torch.long)
    done = torch.tensor([False, True, False])  # a row already stopped picks stop again
    k = stages.greedy_pick.steps
    for _ in range(2):
        fused = stages.greedy_pick(stages.step, state, constraint, prev, done)
        eager = GreedyRun(k)(stages.step, state, constraint, prev, done)
        tok, gain, logp, attn, done, state, constraint = fused
        assert tok.shape == (3, k) and logp.shape[:2] == attn.shape[:2] == (3, k)
        assert tok.tolist() == eager[0].tolist() and done.tolist() == eager[4].tolist()
        assert tok[1].tolist() == [STOP] * k and gain[1] == 0.0
        for a, b in ((gain, eager[1]), (attn, eager[3]), (state["h"], eager[5]["h"])):
            torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)
        allowed = logp > -1e8  # what the mask allowed at each step of the run
        assert torch.equal(allowed, eager[2] > -1e8)
        torch.testing.assert_close(logp[allowed], eager[2][allowed], atol=1e-4, rtol=1e-4)
        assert constraint.current.tolist() == eager[6].current.tolist()
        assert constraint.gt is eager[6].gt  # the map's tensors are kept, not copied
        prev = tok[:, -1]


@pytest.mark.parametrize("cf_runs", [False, True])
def test_the_compiled_beam_run_is_the_eager_one(tmp_path: Path, cf_runs: bool) -> None:
    stages, first, first_constraint = _first_step(tmp_path, cf_runs, 2)
    k = 3
    index = torch.arange(2).repeat_interleave(k)
    state = select_state(first, index)
    constraint = first_constraint.select(index)
    scores = torch.tensor([[0.0, -1e12, -1e12]] * 2)
    prev = torch.zeros(2 * k, dtype=torch.long)
    done = torch.zeros(2 * k, dtype=torch.bool)
    steps = stages.beam_pick.steps
    assert steps > 1
    for _ in range(2):
        fused = stages.beam_pick(stages.step, state, constraint, prev, done, scores)
        eager = BeamRun(steps)(stages.step, state, constraint, prev, done, scores)
        assert fused[1].shape == fused[2].shape == (2 * k, steps)
        for i in (1, 2, 5):  # each step's sources and tokens, the rows done
            assert fused[i].tolist() == eager[i].tolist()
        torch.testing.assert_close(fused[0], eager[0], atol=1e-3, rtol=1e-4)
        torch.testing.assert_close(fused[4], eager[4], atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(fused[6]["h"], eager[6]["h"], atol=1e-4, rtol=1e-4)
        assert fused[6]["edges"] is state["edges"]  # read-only state stays where it is
        assert fused[7].current.tolist() == eager[7].current.tolist()
        scores, prev, done, state, constraint = (fused[0], fused[2][:, -1], fused[5], fused[6],
                                                 fused[7])


def test_a_beam_run_is_its_steps_one_at_a_time(tmp_path: Path) -> None:
    stages, first, first_constraint = _first_step(tmp_path, False, 2)
    index = torch.arange(2).repeat_interleave(2)
    state, constraint = select_state(first, index), first_constraint.select(index)
    scores = torch.tensor([[0.0, -1e12]] * 2)
    prev = torch.zeros(4, dtype=torch.long)
    done = torch.zeros(4, dtype=torch.bool)
    run = BeamRun(3)(stages.step, state, constraint, prev, done, scores)
    for t in range(3):
        scores, src, tok, logp, attn, done, state, constraint = beam_pick(
            stages.step, state, constraint, prev, done, scores)
        assert run[1][:, t].tolist() == src.tolist() and run[2][:, t].tolist() == tok.tolist()
        assert torch.equal(run[3][:, t], logp) and torch.equal(run[4][:, t], attn)
        prev = tok
    assert torch.equal(run[0], scores) and run[5].tolist() == done.tolist()
    assert torch.equal(run[6]["h"], state["h"])


def test_a_compiled_run_refuses_a_constraint_of_another_kind(tmp_path: Path) -> None:
    stages, state, constraint = _first_step(tmp_path, False, 2)  # traced on EdgeConstraint
    runs = RunConstraint.start(constraint.gt, ["O-1", "O-1"])
    with pytest.raises(TypeError, match="traced on EdgeConstraint, not RunConstraint"):
        stages.greedy_pick(stages.step, state, runs, torch.zeros(2, dtype=torch.long),
                           torch.zeros(2, dtype=torch.bool))
