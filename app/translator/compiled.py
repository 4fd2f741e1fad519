"""The edge pointer's decoding stages, exported from the torch module and run by ONNX Runtime.

Eager torch spends most of a lone request's time dispatching small operations
one by one from Python. :class:`CompiledStages` exports the three tensor stages
of a loaded model (:class:`app.translator.models.edge_pointer.DecodingStages`:
``edge_states``, ``word_states`` and ``step``; an ensemble's run every member in
one graph) with ``torch.onnx.export``, and runs them in ONNX Runtime. The math
is the torch module's, traced; nothing is written a second time. Everything else,
node ids, the memories, the mask and the search, is the same Python that eager
decoding runs (:func:`app.translator.models.edge_pointer.plan_edges`).

Greedy and beam search get a graph each for their whole step,
:func:`~app.translator.decoding.search.greedy_pick` and
:func:`~app.translator.decoding.search.beam_pick` (the mask, the model's step, the
pick and the constraint's advance), exported around the model's step
(:mod:`app.translator.compiled_picks`), so that a decoding step is one session run
and no torch operations around it. Every exported step scores every edge
(:func:`app.translator.compiled_picks.every_edge`).

Sessions take torch tensors in and give torch tensors back (``numpy()`` and
``from_numpy`` share memory), so the search cannot tell the engines apart.
``tests/test_compiled.py`` checks that both give the same plans.
"""

from __future__ import annotations

import dataclasses
import io
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from app.translator.compiled_picks import (
    BEAM,
    BEAM_RUN_STEPS,
    GREEDY,
    RUN_STEPS,
    CompiledPick,
    PickModule,
    example_inputs,
    input_name,
    leaves,
)
from app.translator.decoding.constraints import EdgeConstraint, RunConstraint
from app.translator.decoding.search import BeamRun, GreedyRun, State
from app.translator.models.edge_pointer import EDGE_INPUTS

__all__ = ["CompiledStages", "OPSET", "compile_stages"]

OPSET = 17
UPDATED = ("h", "ctx")  # the state a step changes; the rest is read only


def _is_updated(key: str) -> bool:
    return key.rpartition(":")[2] in UPDATED


class _Step(nn.Module):
    """``model.step`` over a flat, named state, for export."""

    def __init__(self, model: Any, keys: Sequence[str]):
        super().__init__()
        self.model = model
        self.keys = list(keys)

    def forward(self, prev: torch.Tensor, *values: torch.Tensor) -> tuple[torch.Tensor, ...]:
        state = dict(zip(self.keys, values, strict=True))
        logits, attention, new = self.model.step(state, prev, None)  # every edge scored
        return (logits, attention, *(new[k] for k in self.keys if _is_updated(k)))


class _Call(nn.Module):
    """One method of the model as a module's forward, for export."""

    def __init__(self, model: nn.Module, method: str):
        super().__init__()
        self.model = model
        self.method = method

    def forward(self, *inputs: torch.Tensor) -> Any:
        return getattr(self.model, self.method)(*inputs)


def _export(module: nn.Module, inputs: Sequence[torch.Tensor], names: Sequence[str],
            outputs: Sequence[str], *, free: Sequence[str] = ()) -> bytes:
    """ONNX bytes of ``module(*inputs)``; every input axis is dynamic but the feature axis
    (the last one of a float tensor, which the weights fix), and every axis of the inputs
    named in ``free`` (a beam's scores, ``(rows, k)``)."""
    axes = {n: {d: f"{n}_{d}" for d in range(t.dim() - (t.is_floating_point()
                                                        and n not in free))}
            for n, t in zip(names, inputs, strict=True)}
    module.eval()  # the exporter puts the module back in the mode it found it in
    buf = io.BytesIO()
    with warnings.catch_warnings():  # the TorchScript-based exporter warns it is old
        warnings.simplefilter("ignore")
        torch.onnx.export(module, tuple(inputs), buf,  # type: ignore[arg-type]
                          input_names=list(names),
                          output_names=list(outputs), dynamic_axes=axes, opset_version=OPSET,
                          dynamo=False)
    return buf.getvalue()


def _session(onnx: bytes, threads: int) -> Any:
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.log_severity_level = 3
    return ort.InferenceSession(onnx, options, providers=["CPUExecutionProvider"])


class CompiledStages:
    """:class:`DecodingStages` backed by ONNX Runtime sessions exported from ``model``."""

    def __init__(self, sessions: dict[str, Any], state_keys: Sequence[str], seconds: float,
                 picks: Sequence[PickModule]):
        self.sessions = sessions
        self.state_keys = list(state_keys)
        self.updated = [k for k in self.state_keys if _is_updated(k)]
        self.step_inputs = ["prev", *(input_name(k) for k in self.state_keys)]
        self.export_seconds = seconds
        compiled = {m.kind.name: CompiledPick(m, sessions[m.kind.name], self._run)
                    for m in picks}
        # the searches' whole steps (app.translator.compiled_picks), as search_edges asks
        self.greedy_pick, self.beam_pick = compiled[GREEDY.name], compiled[BEAM.name]

    @staticmethod
    def _run(session: Any, names: Sequence[str], values: Sequence[torch.Tensor]
             ) -> list[torch.Tensor]:
        feeds = {n: v.numpy() for n, v in zip(names, values, strict=True)}
        return [torch.from_numpy(np.ascontiguousarray(a)) for a in session.run(None, feeds)]

    def edge_states(self, *inputs: torch.Tensor) -> torch.Tensor:
        return self._run(self.sessions["edge_states"], EDGE_INPUTS, inputs)[0]

    def word_states(self, words: torch.Tensor, lengths: torch.Tensor
                    ) -> tuple[torch.Tensor, ...]:
        return tuple(self._run(self.sessions["word_states"], ("words", "lengths"),
                               (words, lengths)))

    def step(self, state: State, prev: torch.Tensor, allowed: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, State]:
        """The model's step over every edge (``every_edge``: the search masks them)."""
        del allowed
        out = self._run(self.sessions["step"], self.step_inputs,
                        [prev, *(state[k] for k in self.state_keys)])
        return out[0], out[1], dict(state, **dict(zip(self.updated, out[2:], strict=True)))


def compile_stages(model: Any, batch: Any, *, threads: int = 1, run_steps: int = RUN_STEPS,
                   beam_steps: int = BEAM_RUN_STEPS) -> CompiledStages:
    """Export ``model``'s stages (traced on ``batch``, an inference batch of two rows or
    more) and open them in ONNX Runtime; greedy search's graph takes ``run_steps`` steps
    a run, beam search's ``beam_steps``."""
    t0 = time.perf_counter()
    model.eval()
    with torch.no_grad():
        edge_in = model.edge_inputs(batch, model.keep_memory(batch))
        encoded = model.edge_states(*edge_in)
        words = model.word_states(batch.words, batch.word_lengths)
        state = model.decoding_state(batch, words, encoded, None)
        keys = sorted(state)
        prev = torch.zeros(batch.size, dtype=torch.long)
        constraint = (RunConstraint if model.config.cf_runs else EdgeConstraint).start(
            batch.gt, batch.starts)
        word_names = [f"w{i}" for i in range(len(words))]
        updated = [k for k in keys if _is_updated(k)]
        picks = []
        for kind in (dataclasses.replace(GREEDY, fn=GreedyRun(run_steps)),
                     dataclasses.replace(BEAM, fn=BeamRun(beam_steps))):
            example, kind_constraint = example_inputs(kind, state, constraint, keys, batch.size)
            module = PickModule(kind, model, keys, updated, kind_constraint, example)
            parts = leaves(kind_constraint)
            picks.append((module, [*example, *(parts[k] for k in module.parts)]))
        onnx = {
            "edge_states": _export(_Call(model, "edge_states"), edge_in, EDGE_INPUTS,
                                   ["encoded"]),
            "word_states": _export(_Call(model, "word_states"),
                                   (batch.words, batch.word_lengths), ("words", "lengths"),
                                   word_names),
            "step": _export(_Step(model, keys), (prev, *(state[k] for k in keys)),
                            ["prev", *(input_name(k) for k in keys)],
                            ["logits", "attention", *(f"new_{input_name(k)}" for k in updated)]),
        }
        for module, inputs in picks:
            onnx[module.kind.name] = _export(module, inputs, module.inputs(), module.outputs(),
                                             free=module.kind.extra)
    sessions = {name: _session(data, threads) for name, data in onnx.items()}
    return CompiledStages(sessions, keys, time.perf_counter() - t0, [m for m, _ in picks])
