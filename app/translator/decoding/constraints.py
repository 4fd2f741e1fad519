"""Where the map constrains decoding: the output masks of Eq. 8, in one module.

Every decoder's allowed set comes from here, in training (teacher forcing) and in
search alike, and :func:`apply_mask` is the one place a mask is applied, with the
one constant ``NEG_INF``. The stop symbol is always allowed, so no row is ever
fully masked. A :class:`Constraint` is a hook the search calls before each pick:

- :class:`BehaviorConstraint`: behaviors possible from the SET of nodes the plan so
  far may have reached (on a place-level map one behavior can lead to several);
- :class:`EdgeConstraint`: stop, or an edge leaving the current node;
- :class:`RunConstraint`: stop, or a cf-run token (k loops, then an edge) leaving it;
- :class:`NoConstraint`: every token (the "without mask" rows).

>>> from app.maps import NavMap
>>> from app.graph.behavioral import BehavioralGraph
>>> m = NavMap.model_validate({"id": "t", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
...               {"source": "C-1", "behavior": "cf", "target": "C-1"}]})
>>> gt = GraphTensors.from_graphs([BehavioralGraph(m)])
>>> here = BehaviorConstraint.start(gt, ["O-1"])
>>> [OUTPUT_VOCAB[i] for i in here.allowed()[0].nonzero().flatten().tolist()]
['<stop>', 'oor']
>>> there = here.advance(torch.tensor([OUTPUT_VOCAB.index("oor")]))
>>> [OUTPUT_VOCAB[i] for i in there.allowed()[0].nonzero().flatten().tolist()]
['<stop>', 'cf']
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch

from app.graph.behaviors import BEHAVIOR_INDEX, NEG_INF, OUTPUT_VOCAB, STOP
from app.translator.batch import IGNORE, GraphTensors
from app.translator.decoding.runtokens import MAX_RUN, RUN_CHOICES, token

__all__ = ["BEHAVIOR_INDEX", "NEG_INF", "OUTPUT_VOCAB", "STOP", "BehaviorConstraint",
           "Constraint", "EdgeConstraint", "GraphTensors", "NoConstraint", "RunConstraint",
           "apply_mask", "behavior_mask", "edge_mask", "run_targets", "self_loops"]

CF = BEHAVIOR_INDEX["cf"]


class Constraint(Protocol):
    """The mask hook. ``allowed`` must keep the stop symbol allowed in every row."""

    def allowed(self) -> torch.Tensor:  # (R, V) bool
        ...

    def advance(self, tokens: torch.Tensor) -> Constraint:  # tokens (R,)
        ...

    def select(self, index: torch.Tensor) -> Constraint:  # keep/reorder rows
        ...

    def reorder(self, index: torch.Tensor) -> Constraint:
        """:meth:`select` where ``index`` only moves hypotheses among the rows of one map
        and start (a beam's): what depends on the map alone is kept as it is."""
        ...


def apply_mask(logits: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
    """Eq. 8: add ``NEG_INF`` to every disallowed logit. The one place a mask is applied."""
    return logits + (~allowed).to(logits.dtype) * NEG_INF  # (R, V)


def behavior_mask(gt: GraphTensors, node_sets: torch.Tensor) -> torch.Tensor:
    """Allowed outputs ``(B, V)`` over :data:`OUTPUT_VOCAB`, stop always included."""
    active = gt._active(node_sets).float()  # (B, E)
    allowed = torch.zeros(node_sets.shape[0], len(OUTPUT_VOCAB))
    allowed.scatter_add_(1, gt.beh.clamp(min=0), active)  # (B, V)
    mask = allowed > 0
    mask[:, STOP] = True
    return mask


def edge_mask(gt: GraphTensors, current: torch.Tensor) -> torch.Tensor:
    """Allowed choices ``(B, 1 + E)`` for an edge-pointing decoder: stop, then each edge."""
    out = (gt.src == current[:, None]) & (gt.beh >= 0)  # (B, E)
    stop = torch.ones(current.shape[0], 1, dtype=torch.bool)
    return torch.cat([stop, out], dim=1)


@dataclass(frozen=True)
class NoConstraint:
    """Every token allowed (the "without mask" rows)."""

    vocab: int
    rows: int

    def allowed(self) -> torch.Tensor:
        return torch.ones(self.rows, self.vocab, dtype=torch.bool)

    def advance(self, tokens: torch.Tensor) -> NoConstraint:
        return self

    def select(self, index: torch.Tensor) -> NoConstraint:
        return NoConstraint(self.vocab, int(index.shape[0]))

    def reorder(self, index: torch.Tensor) -> NoConstraint:
        return self


@dataclass(frozen=True)
class BehaviorConstraint:
    """Behaviors possible from the SET of nodes the plan so far may have reached."""

    gt: GraphTensors
    node_sets: torch.Tensor  # (R, N) bool

    @classmethod
    def start(cls, gt: GraphTensors, starts: list[str]) -> BehaviorConstraint:
        return cls(gt, gt.start_sets(starts))

    def allowed(self) -> torch.Tensor:
        return behavior_mask(self.gt, self.node_sets)  # (R, V)

    def advance(self, tokens: torch.Tensor) -> BehaviorConstraint:
        nxt = self.gt.advance(self.node_sets, tokens)  # (R, N)
        return BehaviorConstraint(self.gt, nxt)

    def select(self, index: torch.Tensor) -> BehaviorConstraint:
        return BehaviorConstraint(self.gt.select(index),
                                  self.node_sets.index_select(0, index))

    def reorder(self, index: torch.Tensor) -> BehaviorConstraint:
        return BehaviorConstraint(self.gt, self.node_sets.index_select(0, index))


@dataclass(frozen=True)
class EdgeConstraint:
    """For edge-pointing decoders: stop, or an edge leaving the current node (1 + E tokens)."""

    gt: GraphTensors
    current: torch.Tensor  # (R,) node index

    @classmethod
    def start(cls, gt: GraphTensors, starts: list[str]) -> EdgeConstraint:
        idx = [gt.node_index[r][s] for r, s in enumerate(starts)]
        return cls(gt, torch.tensor(idx, dtype=torch.long))

    def allowed(self) -> torch.Tensor:
        return edge_mask(self.gt, self.current)  # (R, 1 + E)

    def advance(self, tokens: torch.Tensor) -> EdgeConstraint:
        return EdgeConstraint(self.gt, self.gt.follow(self.current, tokens))

    def select(self, index: torch.Tensor) -> EdgeConstraint:
        return EdgeConstraint(self.gt.select(index),
                              self.current.index_select(0, index))

    def reorder(self, index: torch.Tensor) -> EdgeConstraint:
        return EdgeConstraint(self.gt, self.current.index_select(0, index))


def self_loops(gt: GraphTensors) -> tuple[torch.Tensor, torch.Tensor]:
    """``is_loop (B, E)`` for cf self-loop edges and ``loop_of (B, N)``: each node's loop or -1."""
    is_loop = (gt.beh == CF) & (gt.src == gt.dst)  # (B, E)
    loop_of = torch.full((gt.src.shape[0], gt.num_nodes), -1, dtype=torch.long)
    rows, cols = is_loop.nonzero(as_tuple=True)
    loop_of[rows, gt.src[rows, cols]] = cols
    return is_loop, loop_of


def run_targets(target_edges: torch.Tensor, is_loop: torch.Tensor) -> torch.Tensor:
    """Per-edge gold targets ``(B, S)`` (1 + edge, 0 stop) → cf-run tokens ``(B, S')``."""
    rows: list[list[int]] = []
    loops = is_loop.tolist()
    for r, steps in enumerate(target_edges.tolist()):
        out: list[int] = []
        run = 0
        for t in steps:
            if t == IGNORE:
                break
            if t == STOP:
                out.append(STOP if run == 0 else IGNORE)
                break
            if loops[r][t - 1]:
                run += 1
                continue
            out.append(token(edge=t - 1, run=run) if run <= MAX_RUN else IGNORE)
            run = 0
        rows.append(out)
    width = max(len(r) for r in rows)
    result = torch.full((len(rows), width), IGNORE, dtype=torch.long)
    for r, out in enumerate(rows):
        result[r, : len(out)] = torch.tensor(out, dtype=torch.long)
    return result


@dataclass(frozen=True)
class RunConstraint:
    """Allowed cf-run tokens ``(R, 1 + E * RUN_CHOICES)`` at each row's current node."""

    gt: GraphTensors
    current: torch.Tensor  # (R,) node index
    is_loop: torch.Tensor  # (R, E)
    loop_of: torch.Tensor  # (R, N)

    @classmethod
    def start(cls, gt: GraphTensors, starts: list[str]) -> RunConstraint:
        is_loop, loop_of = self_loops(gt)
        idx = [gt.node_index[r][s] for r, s in enumerate(starts)]
        return cls(gt, torch.tensor(idx, dtype=torch.long), is_loop, loop_of)

    def allowed(self) -> torch.Tensor:
        edges = (self.gt.src == self.current[:, None]) & (self.gt.beh >= 0) & ~self.is_loop
        has_loop = self.loop_of.gather(1, self.current[:, None]) >= 0  # (R, 1)
        runs = torch.zeros(RUN_CHOICES, dtype=torch.bool)
        runs[0] = True
        by_run = runs[None, None, :] | has_loop[:, :, None]  # (R, 1, K)
        pairs = (edges[:, :, None] & by_run).reshape(edges.shape[0], -1)  # (R, E*K)
        stop = torch.ones(edges.shape[0], 1, dtype=torch.bool)
        return torch.cat([stop, pairs], dim=1)

    def advance(self, tokens: torch.Tensor) -> RunConstraint:
        edge = ((tokens - 1) // RUN_CHOICES).clamp(min=0)
        nxt = self.gt.dst.gather(1, edge[:, None]).squeeze(1)
        current = torch.where(tokens > 0, nxt, self.current)
        return RunConstraint(self.gt, current, self.is_loop, self.loop_of)

    def select(self, index: torch.Tensor) -> RunConstraint:
        return RunConstraint(self.gt.select(index),
                             self.current.index_select(0, index),
                             self.is_loop.index_select(0, index),
                             self.loop_of.index_select(0, index))

    def reorder(self, index: torch.Tensor) -> RunConstraint:
        return RunConstraint(self.gt, self.current.index_select(0, index), self.is_loop,
                             self.loop_of)
