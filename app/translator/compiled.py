"""The edge pointer's decoding stages, exported from the torch module and run by ONNX Runtime.

Eager torch spends most of a lone request's time dispatching small operations
one by one from Python. :class:`CompiledStages` exports the three tensor stages
of a loaded model (:class:`app.translator.models.edge_pointer.DecodingStages`:
``edge_states``, ``word_states`` and ``step``; an ensemble's run every member in
one graph) with ``torch.onnx.export``, and runs them in ONNX Runtime. The math
is the torch module's, traced; nothing is written a second time. Everything else,
node ids, the memories, the mask and the search, is the same Python that eager
decoding runs (:func:`app.translator.models.edge_pointer.plan_edges`).

Greedy search, what a lone request runs, gets a fourth graph: its whole step,
:func:`app.translator.decoding.search.greedy_pick` (the mask, the model's step,
the pick and the constraint's advance), exported around the model's step, so
that a decoding step is one session run and no torch operations around it.
Both exported steps score every edge (:func:`_every_edge`).

Sessions take torch tensors in and give torch tensors back (``numpy()`` and
``from_numpy`` share memory), so the search cannot tell the engines apart.
``tests/test_compiled.py`` checks that both give the same plans.
"""

from __future__ import annotations

import dataclasses
import io
import operator
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from app.translator.decoding.constraints import EdgeConstraint, RunConstraint
from app.translator.decoding.search import State, StepFunction, greedy_pick
from app.translator.models.edge_pointer import EDGE_INPUTS

__all__ = ["CompiledStages", "OPSET", "compile_stages"]

OPSET = 17
UPDATED = ("h", "ctx")  # the state a step changes; the rest is read only


def _is_updated(key: str) -> bool:
    return key.rpartition(":")[2] in UPDATED


def _every_edge(model: Any) -> StepFunction:
    """``model.step`` scoring every edge, not only those the mask allows: in an exported
    graph, picking the allowed columns out (a NonZero, a scatter) costs more than scoring
    them all, and the search masks the rest either way."""
    return lambda state, prev, allowed: model.step(state, prev, None)


class _Step(nn.Module):
    """``model.step`` over a flat, named state, for export."""

    def __init__(self, model: Any, keys: Sequence[str]):
        super().__init__()
        self.model = model
        self.keys = list(keys)

    def forward(self, prev: torch.Tensor, *values: torch.Tensor) -> tuple[torch.Tensor, ...]:
        state = dict(zip(self.keys, values, strict=True))
        logits, attention, new = self.model.step(state, prev, None)  # every edge
        return (logits, attention, *(new[k] for k in self.keys if _is_updated(k)))


def _leaves(obj: Any, prefix: str = "") -> dict[str, torch.Tensor]:
    """The tensors of a constraint, nested dataclasses included, by dotted field name."""
    out: dict[str, torch.Tensor] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, torch.Tensor):
            out[prefix + f.name] = value
        elif dataclasses.is_dataclass(value):
            out.update(_leaves(value, f"{prefix}{f.name}."))
    return out


def _with_leaves(obj: Any, values: dict[str, torch.Tensor]) -> Any:
    """``obj`` with the tensors ``values`` (by :func:`_leaves` name) in place of its own."""
    changes: dict[str, Any] = {}
    nested: dict[str, dict[str, torch.Tensor]] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            changes[head] = value
    for head, inner in nested.items():
        changes[head] = _with_leaves(getattr(obj, head), inner)
    return dataclasses.replace(obj, **changes)


class _Pick(nn.Module):
    """:func:`greedy_pick` around ``model.step`` over a flat state and the tensors of a
    constraint like ``template``, for export; ``advanced`` names the constraint tensors a
    pick replaces."""

    def __init__(self, model: Any, keys: Sequence[str], template: Any,
                 advanced: Sequence[str]):
        super().__init__()
        self.model = model
        self.keys = list(keys)
        self.template = template
        self.parts = sorted(_leaves(template))
        self.advanced = list(advanced)

    def forward(self, prev: torch.Tensor, done: torch.Tensor, *values: torch.Tensor
                ) -> tuple[torch.Tensor, ...]:
        n = len(self.keys)
        state = dict(zip(self.keys, values[:n], strict=True))
        constraint = _with_leaves(self.template, dict(zip(self.parts, values[n:], strict=True)))
        tok, gain, logp, attn, done, new, constraint = greedy_pick(
            _every_edge(self.model), state, constraint, prev, done)
        parts = _leaves(constraint)
        return (tok, gain, logp, attn, done, *(new[k] for k in self.keys if _is_updated(k)),
                *(parts[k] for k in self.advanced))


class _Call(nn.Module):
    """One method of the model as a module's forward, for export."""

    def __init__(self, model: nn.Module, method: str):
        super().__init__()
        self.model = model
        self.method = method

    def forward(self, *inputs: torch.Tensor) -> Any:
        return getattr(self.model, self.method)(*inputs)


def _export(module: nn.Module, inputs: Sequence[torch.Tensor], names: Sequence[str],
            outputs: Sequence[str]) -> bytes:
    """ONNX bytes of ``module(*inputs)``; every input axis is dynamic but the feature axis
    (the last one of a float tensor), which the weights fix."""
    axes = {n: {d: f"{n}_{d}" for d in range(t.dim() - t.is_floating_point())}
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


def _onnx_name(key: str) -> str:
    return "s_" + key.replace(":", "_")


class CompiledStages:
    """:class:`DecodingStages` backed by ONNX Runtime sessions exported from ``model``."""

    def __init__(self, sessions: dict[str, Any], state_keys: Sequence[str], seconds: float,
                 pick: _Pick):
        self.sessions = sessions
        self.state_keys = list(state_keys)
        self.updated = [k for k in self.state_keys if _is_updated(k)]
        self.step_inputs = ["prev", *(_onnx_name(k) for k in self.state_keys)]
        self.export_seconds = seconds
        self.constraint_type = type(pick.template)
        self.advanced = pick.advanced
        self._parts = [operator.attrgetter(name) for name in pick.parts]
        self.pick_inputs = ["prev", "done", *(_onnx_name(k) for k in self.state_keys),
                            *(_onnx_name(k) for k in pick.parts)]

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
        """The model's step over every edge (:func:`_every_edge`: the search masks them)."""
        del allowed
        out = self._run(self.sessions["step"], self.step_inputs,
                        [prev, *(state[k] for k in self.state_keys)])
        return out[0], out[1], dict(state, **dict(zip(self.updated, out[2:], strict=True)))

    def greedy_pick(self, step: StepFunction, state: State, constraint: Any,
                    prev: torch.Tensor, done: torch.Tensor) -> Any:
        """:func:`greedy_pick` in one session run, with this stages' own step (``step``
        must be :meth:`step`); a constraint of another kind than exported picks eagerly."""
        if type(constraint) is not self.constraint_type:
            return greedy_pick(step, state, constraint, prev, done)
        out = self._run(self.sessions["pick"], self.pick_inputs,
                        [prev, done, *(state[k] for k in self.state_keys),
                         *(part(constraint) for part in self._parts)])
        u = 5 + len(self.updated)
        new = dict(state, **dict(zip(self.updated, out[5:u], strict=True)))
        advanced = _with_leaves(constraint, dict(zip(self.advanced, out[u:], strict=True)))
        return (*out[:5], new, advanced)


def compile_stages(model: Any, batch: Any, *, threads: int = 1) -> CompiledStages:
    """Export ``model``'s stages (traced on ``batch``, an inference batch of two rows or
    more) and open them in ONNX Runtime."""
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
        pick = _pick_module(model, keys, state, constraint, prev)
        onnx = {
            "edge_states": _export(_Call(model, "edge_states"), edge_in, EDGE_INPUTS,
                                   ["encoded"]),
            "word_states": _export(_Call(model, "word_states"),
                                   (batch.words, batch.word_lengths), ("words", "lengths"),
                                   word_names),
            "step": _export(_Step(model, keys), (prev, *(state[k] for k in keys)),
                            ["prev", *(_onnx_name(k) for k in keys)],
                            ["logits", "attention", *(f"new_{_onnx_name(k)}" for k in keys
                                                      if _is_updated(k))]),
            "pick": _export(pick, _pick_inputs(pick, state, constraint, prev),
                            ["prev", "done", *(_onnx_name(k) for k in keys),
                             *(_onnx_name(k) for k in pick.parts)],
                            ["tok", "gain", "logp", "attention", "new_done",
                             *(f"new_{_onnx_name(k)}" for k in keys if _is_updated(k)),
                             *(f"new_{_onnx_name(k)}" for k in pick.advanced)]),
        }
    sessions = {name: _session(data, threads) for name, data in onnx.items()}
    return CompiledStages(sessions, keys, time.perf_counter() - t0, pick)


def _pick_inputs(pick: _Pick, state: State, constraint: Any, prev: torch.Tensor
                 ) -> list[torch.Tensor]:
    parts = _leaves(constraint)
    done = torch.zeros_like(prev, dtype=torch.bool)
    return [prev, done, *(state[k] for k in pick.keys), *(parts[k] for k in pick.parts)]


def _pick_module(model: Any, keys: Sequence[str], state: State, constraint: Any,
                 prev: torch.Tensor) -> _Pick:
    """The greedy pick to export; the constraint tensors it replaces are those one eager
    pick gives back anew (the rest, the map's, it only reads)."""
    done = torch.zeros_like(prev, dtype=torch.bool)
    advanced = greedy_pick(model.step, dict(state), constraint, prev, done)[-1]
    before, after = _leaves(constraint), _leaves(advanced)
    return _Pick(model, keys, constraint,
                 [k for k in sorted(after) if after[k] is not before[k]])
