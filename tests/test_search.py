"""The searches' own bookkeeping: stopped rows leaving a greedy batch, beams reordering
only the state a step replaced. Both must leave every plan as it was."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from translator_fixture import fixture_data, save_tiny

from app.translator.api import Translator
from app.translator.decoding.constraints import STOP, EdgeConstraint, NoConstraint
from app.translator.decoding.search import (
    BeamRun,
    BeamSearch,
    GreedyRun,
    GreedySearch,
    Hypothesis,
    State,
    reorder_state,
)

V = 4


class CountingStep:
    """A toy model: row ``r`` says token 1 + (t % 3) until step ``length[r]``, then stops.
    Its attention is the step count; it records how many rows each call got."""

    def __init__(self) -> None:
        self.rows: list[int] = []

    def __call__(self, state: State, prev: torch.Tensor, allowed: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor, State]:
        self.rows.append(prev.shape[0])
        t, length = state["t"], state["length"]
        logits = torch.zeros(prev.shape[0], V)
        logits[torch.arange(prev.shape[0]), 1 + t % 3] = 2.0 + 0.1 * length.float()
        logits[:, STOP] = torch.where(t >= length, 5.0, -1.0)
        attention = torch.stack([t.float(), length.float()], 1)  # (R, 2)
        return logits, attention, dict(state, t=t + 1)


def _greedy(lengths: list[int], steps: int = 1) -> tuple[list[Hypothesis], list[int]]:
    step = CountingStep()
    state = {"t": torch.zeros(len(lengths), dtype=torch.long),
             "length": torch.tensor(lengths)}
    hyps = GreedySearch(GreedyRun(steps)).search(step, state, NoConstraint(V, len(lengths)),
                                                 rows=len(lengths), max_steps=12)
    return [h[0] for h in hyps], step.rows


def test_greedy_batch_drops_stopped_rows_and_plans_each_row_as_alone() -> None:
    lengths = [1, 6, 2, 9, 2, 3, 15, 4]  # 15: runs out of steps without a stop
    batch, rows_seen = _greedy(lengths)
    alone = [_greedy([n])[0][0] for n in lengths]
    for b, a in zip(batch, alone, strict=True):
        assert (b.tokens, b.stopped, b.attention.tolist(), b.log_probs.tolist()) == (
            a.tokens, a.stopped, a.attention.tolist(), a.log_probs.tolist())
        assert b.score == a.score
    assert [len(h.tokens) for h in batch] == [min(n, 12) for n in lengths]
    assert rows_seen[0] == len(lengths)


def test_runs_of_steps_plan_as_single_steps_and_end_alone_before_max_steps() -> None:
    lengths = [1, 6, 2, 9, 2, 3, 15, 4]
    single, _ = _greedy(lengths)
    runs, rows_seen = _greedy(lengths, steps=5)
    for r, s in zip(runs, single, strict=True):
        assert (r.tokens, r.stopped, r.attention.tolist(), r.log_probs.tolist()) == (
            s.tokens, s.stopped, s.attention.tolist(), s.log_probs.tolist())
        assert r.score == pytest.approx(s.score)
    assert len(rows_seen) == 12  # 5 + 5, then 1 + 1: no run passes max_steps
    assert rows_seen[:5] == [len(lengths)] * 5  # a row stopped within a run steps to its end
    assert rows_seen[-1] < len(lengths)  # stopped rows left the batch
    assert rows_seen == sorted(rows_seen, reverse=True)


def test_reorder_state_moves_only_what_the_step_replaced() -> None:
    shared = {"enc": torch.arange(6.0).reshape(3, 2), "h": torch.zeros(3, 1)}
    state = dict(shared, h=torch.tensor([[1.0], [2.0], [3.0]]))
    index = torch.tensor([2, 2, 0])
    out = reorder_state(state, index, shared)
    assert out["enc"] is shared["enc"]
    assert out["h"].flatten().tolist() == [3.0, 3.0, 1.0]


def _tiny_model_and_batch(tmp_path: Path) -> tuple[Any, Any]:
    """A tiny edge pointer saved and loaded, and a batch of every fixture request."""
    translator = Translator.load(save_tiny(tmp_path, "edge-pointer", cf_runs=False))
    examples, maps = fixture_data()
    assert translator.edge_model is not None
    return translator.edge_model, translator.featurizer.batch(
        [(maps[e.map_id], e.start, e.instruction) for e in examples])


def test_beam_search_on_a_real_model_plans_as_when_every_tensor_is_moved(
        tmp_path: Path) -> None:
    """A step that returns fresh copies of every tensor makes the beam move them all: the
    hypotheses must be the same as when the unchanged ones stay in place."""
    model, batch = _tiny_model_and_batch(tmp_path)
    def fresh(state: State, prev: torch.Tensor, allowed: torch.Tensor
              ) -> tuple[torch.Tensor, torch.Tensor, State]:
        logits, attention, new = model.step(state, prev, allowed)
        return logits, attention, {k: v.clone() for k, v in new.items()}

    with torch.inference_mode():
        found = {}
        for name, step in (("kept", model.step), ("moved", fresh)):
            found[name] = BeamSearch(3).search(
                step, model.initial_state(batch),
                EdgeConstraint.start(batch.gt, batch.starts), rows=batch.size,
                max_steps=12, start_token=STOP)
    assert found["kept"] == found["moved"]
    assert any(len(hyps) > 1 for hyps in found["kept"])


@pytest.mark.parametrize("steps", [2, 3, 5])
def test_beam_search_in_runs_of_steps_finds_the_hypotheses_of_single_steps(
        tmp_path: Path, steps: int) -> None:
    """Runs of several beam steps a call (as the compiled engine takes them) give the same
    hypotheses as single steps, a run that would pass max_steps ending one step at a time."""
    model, batch = _tiny_model_and_batch(tmp_path)
    with torch.inference_mode():
        found = {k: BeamSearch(3, BeamRun(k)).search(
            model.step, model.initial_state(batch),
            EdgeConstraint.start(batch.gt, batch.starts), rows=batch.size, max_steps=7,
            start_token=STOP) for k in (1, steps)}
    assert [[h.tokens for h in hyps] for hyps in found[steps]] == \
        [[h.tokens for h in hyps] for hyps in found[1]]
    for run, single in zip(found[steps], found[1], strict=True):
        for a, b in zip(run, single, strict=True):
            assert a.score == pytest.approx(b.score, abs=1e-5) and a.stopped == b.stopped
            assert np.allclose(a.attention, b.attention, atol=1e-6)
