"""Runs of ``cf`` joined to the edge that ends them: the edge-pointer's "cf-run" tokens.

On a place-level map a corridor's ``cf`` is a self-loop, and how many times it
repeats before a turn or a door is the hardest part of a plan. Deciding it one
loop at a time means deciding before the decoder knows where the run ends. Here
a decoding step instead picks a pair (k, e): take the current node's ``cf``
loop k times (0 to :data:`MAX_RUN`), then the edge e. So the count is chosen
together with the door or turn that ends the run.

The tokens themselves are plain integers (:mod:`app.translator.decoding.runtokens`);
self-loop ``cf`` edges are never the edge of a token. This module holds their
tensor side: gold targets, and the mask of the tokens allowed at each node.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from app.graph.triplets import TripletEncoding
from app.translator.batch import IGNORE
from app.translator.decoding.constraints import BEHAVIOR_INDEX, STOP, GraphTensors
from app.translator.decoding.runtokens import (
    MAX_RUN,
    RUN_CHOICES,
    edge_choices,
    expand,
    split_token,
    step_rows,
    token,
)
from app.translator.decoding.search import Decoded, Hypothesis, select_graph_rows
from app.translator.plans import edge_plan

__all__ = ["MAX_RUN", "RUN_CHOICES", "RunConstraint", "expand", "run_targets", "self_loops",
           "split_token", "token"]

CF = BEHAVIOR_INDEX["cf"]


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
        return RunConstraint(select_graph_rows(self.gt, index),
                             self.current.index_select(0, index),
                             self.is_loop.index_select(0, index),
                             self.loop_of.index_select(0, index))


def runs_decoded(hyps: list[Hypothesis], encoding: TripletEncoding, start: str) -> Decoded:
    """Best hypothesis as a plan (alternatives after it); attention rows repeat over a run."""
    out = []
    memory = len(encoding.triplets)
    for h in hyps:
        idx = expand(h.tokens, encoding, start)
        behaviors, path = edge_plan(start, [encoding.triplets[i].edge for i in idx])
        end = frozenset([path[-1]]) if path is not None else frozenset()
        attention = step_rows([row[:memory] for row in h.attention], h.tokens, runs=True)
        choices = step_rows([edge_choices(row, memory, runs=True) for row in h.log_probs],
                            h.tokens, runs=True)
        out.append(Decoded(behaviors, path, end, h.score, attention, "triplets", edges=idx,
                           choices=choices))
    if not out:
        return Decoded([], [start], frozenset([start]), 0.0, [], "triplets", edges=[])
    return out[0].with_alternatives(out[1:])
