"""The searches' whole steps, exported around the model's step and run as one session each.

A search step is tensor math from end to end: the constraint's mask, the model's
step, the pick and the constraint's advance (:func:`greedy_pick`,
:func:`beam_pick`). Exported as one graph (:class:`PickModule`, traced from those
very functions), a decoding step is one ONNX Runtime run with no torch operations
around it. Greedy search's graph holds a run of :data:`RUN_STEPS` steps
(:class:`GreedyRun`), and beam search's a run of :data:`BEAM_RUN_STEPS`
(:class:`BeamRun`), so that the steps of a run pay one call's cost between them.
:class:`CompiledPick` runs a graph with the same arguments and results as the
function it was traced from, so a search cannot tell them apart.

A constraint enters the graph as its tensors (:func:`leaves`: ``gt.src``,
``current``, ...); the ones a step replaces (``current``) come back out, the map's
stay where they are.
"""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Callable, Sequence
from typing import Any

import torch
from torch import nn

from app.translator.decoding.search import BeamRun, GreedyRun, State, StepFunction

__all__ = ["BEAM", "BEAM_RUN_STEPS", "GREEDY", "RUN_STEPS", "CompiledPick", "PickKind",
           "PickModule", "every_edge", "example_inputs", "input_name", "leaves", "with_leaves"]

Run = Callable[[Any, Sequence[str], Sequence[torch.Tensor]], list[torch.Tensor]]


@dataclasses.dataclass(frozen=True)
class PickKind:
    """A search step: the function, its inputs after ``prev`` and ``done`` (exported with
    every axis dynamic), and the tensors it returns before the state and the
    constraint."""

    name: str
    fn: GreedyRun | BeamRun
    extra: tuple[str, ...]
    outputs: tuple[str, ...]


RUN_STEPS = 4  # greedy steps one compiled run takes; see docs/speed.md for the measure
BEAM_RUN_STEPS = 4  # and beam steps
GREEDY = PickKind("pick", GreedyRun(RUN_STEPS), (),
                  ("tok", "gain", "logp", "attention", "new_done"))
BEAM = PickKind("beam_pick", BeamRun(BEAM_RUN_STEPS), ("scores",),
                ("new_scores", "src", "tok", "logp", "attention", "new_done"))


def leaves(obj: Any, prefix: str = "") -> dict[str, torch.Tensor]:
    """The tensors of a constraint, nested dataclasses included, by dotted field name."""
    out: dict[str, torch.Tensor] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, torch.Tensor):
            out[prefix + f.name] = value
        elif dataclasses.is_dataclass(value):
            out.update(leaves(value, f"{prefix}{f.name}."))
    return out


def with_leaves(obj: Any, values: dict[str, torch.Tensor]) -> Any:
    """``obj`` with the tensors ``values`` (by :func:`leaves` name) in place of its own."""
    changes: dict[str, Any] = {}
    nested: dict[str, dict[str, torch.Tensor]] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            changes[head] = value
    for head, inner in nested.items():
        changes[head] = with_leaves(getattr(obj, head), inner)
    return dataclasses.replace(obj, **changes)


def every_edge(model: Any) -> StepFunction:
    """``model.step`` scoring every edge, not only those the mask allows: in an exported
    graph, picking the allowed columns out (a NonZero, a scatter) costs more than scoring
    them all, and the search masks the rest either way."""
    return lambda state, prev, allowed: model.step(state, prev, None)


class PickModule(nn.Module):
    """``kind.fn`` around ``model``'s step (:func:`every_edge`) over a flat state (``keys``;
    ``updated`` are those a step replaces) and the tensors of a constraint like
    ``template``, for export.

    The constraint tensors it gives back, ``advanced``, are those one eager step gives
    back anew: the rest, the map's, it only reads.
    """

    def __init__(self, kind: PickKind, model: nn.Module, keys: Sequence[str],
                 updated: Sequence[str], template: Any, example: Sequence[torch.Tensor]):
        super().__init__()
        self.kind, self.model = kind, model  # a submodule: its weights trace as weights
        self.keys, self.updated = list(keys), list(updated)
        self.template = template
        self.parts = sorted(leaves(template))
        prev, done, *extras = example[: 2 + len(kind.extra)]
        state = dict(zip(self.keys, example[2 + len(kind.extra):], strict=False))
        after = leaves(kind.fn(every_edge(model), state, template, prev, done, *extras)[-1])
        before = leaves(template)
        self.advanced = [k for k in sorted(after) if after[k] is not before[k]]

    def inputs(self) -> list[str]:
        return ["prev", "done", *self.kind.extra, *(input_name(k) for k in self.keys),
                *(input_name(k) for k in self.parts)]

    def outputs(self) -> list[str]:
        return [*self.kind.outputs, *(f"new_{input_name(k)}" for k in self.updated),
                *(f"new_{input_name(k)}" for k in self.advanced)]

    def forward(self, prev: torch.Tensor, done: torch.Tensor, *values: torch.Tensor
                ) -> tuple[torch.Tensor, ...]:
        e, n = len(self.kind.extra), len(self.keys)
        state = dict(zip(self.keys, values[e:e + n], strict=True))
        constraint = with_leaves(self.template,
                                 dict(zip(self.parts, values[e + n:], strict=True)))
        *tensors, new, constraint = self.kind.fn(every_edge(self.model), state, constraint,
                                                 prev, done, *values[:e])
        parts = leaves(constraint)
        return (*tensors, *(new[k] for k in self.updated), *(parts[k] for k in self.advanced))


def example_inputs(kind: PickKind, state: State, constraint: Any, keys: Sequence[str],
                   rows: int) -> tuple[list[torch.Tensor], Any]:
    """Inputs to trace ``kind`` on (but the constraint's), from a first decoding state of
    ``rows`` rows (a beam of two for :data:`BEAM`), and the constraint of those rows."""
    extras: list[torch.Tensor] = []
    if kind.name == BEAM.name:
        index = torch.arange(rows).repeat_interleave(2)
        state = {k: v.index_select(0, index) for k, v in state.items()}
        constraint = constraint.select(index)
        extras, rows = [torch.zeros(rows, 2)], rows * 2
    prev = torch.zeros(rows, dtype=torch.long)
    done = torch.zeros(rows, dtype=torch.bool)
    return [prev, done, *extras, *(state[k] for k in keys)], constraint


class CompiledPick:
    """``module.kind.fn`` in one session run, called as that function is; ``step`` must be
    the one the module was traced around, and the constraint of the kind it was traced
    on (its tensors are the graph's inputs)."""

    def __init__(self, module: PickModule, session: Any, run: Run):
        self.kind, self.session, self.run = module.kind, session, run
        self.steps: int = module.kind.fn.steps  # how many steps a run takes
        self.keys, self.updated, self.advanced = module.keys, module.updated, module.advanced
        self.constraint_type = type(module.template)
        self._parts = [operator.attrgetter(name) for name in module.parts]
        self.names = module.inputs()

    def __call__(self, step: StepFunction, state: State, constraint: Any,
                 prev: torch.Tensor, done: torch.Tensor, *extras: torch.Tensor) -> Any:
        if type(constraint) is not self.constraint_type:
            raise TypeError(f"the compiled {self.kind.name} was traced on "
                            f"{self.constraint_type.__name__}, not "
                            f"{type(constraint).__name__}")
        out = self.run(self.session, self.names,
                       [prev, done, *extras, *(state[k] for k in self.keys),
                        *(part(constraint) for part in self._parts)])
        t = len(self.kind.outputs)
        u = t + len(self.updated)
        new = dict(state, **dict(zip(self.updated, out[t:u], strict=True)))
        return (*out[:t], new,
                with_leaves(constraint, dict(zip(self.advanced, out[u:], strict=True))))


def input_name(key: str) -> str:
    """An ONNX input name for a state key or a constraint part."""
    return "s_" + key.replace(":", "_").replace(".", "_")
