"""What a search found, as plans: :class:`Decoded`, from the edge decoders' tokens.

A behavior decoder's hypotheses become plans in :mod:`.paths` (their node path may
need the map); an edge decoder's tokens fix the edges, and so the node path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from app.graph.triplets import TripletEncoding
from app.translator.decoding.runtokens import edge_choices, expand, step_rows
from app.translator.decoding.search import Hypothesis
from app.translator.plans import Rows, edge_plan

__all__ = ["Decoded", "edge_decoded", "runs_decoded"]


@dataclass(frozen=True)
class Decoded:
    """One decoded plan for one input row."""

    behaviors: list[str]
    path: list[str] | None  # start first, one node per behavior; None unless unique
    end_nodes: frozenset[str]  # where the plan may end; empty when it cannot run
    score: float  # log-probability under the (masked) model
    attention: Rows  # one row per decoding step (stop step included)
    attends_to: str = "triplets"  # "triplets" (the row's, in input order) or "words"
    alternatives: list[Decoded] = field(default_factory=list)  # n-best after this one
    edges: list[int] | None = None  # edge decoders: the row's triplet index of each step
    changed: int = 0  # behaviors changed by the baseline's path verification
    # edge decoders: per step (as attention), the probability of each triplet being taken
    choices: Rows = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return bool(self.end_nodes)

    def with_alternatives(self, others: list[Decoded]) -> Decoded:
        return replace(self, alternatives=others)


def edge_decoded(hyps: Sequence[Hypothesis], encoding: TripletEncoding, start: str) -> Decoded:
    """The best hypothesis of an edge-pointing decoder (tokens 1 + triplet index)."""
    out = []
    memory = len(encoding.triplets)
    for h in hyps:
        idx = [t - 1 for t in h.tokens if 0 < t <= memory]
        behaviors, path = edge_plan(start, [encoding.edges[i] for i in idx])
        end = frozenset([path[-1]]) if path is not None else frozenset()
        attention = h.attention[:, :memory]
        choices = edge_choices(h.log_probs, memory, runs=False)
        out.append(Decoded(behaviors, path, end, h.score, attention, "triplets", edges=idx,
                           choices=choices))
    if not out:
        return Decoded([], [start], frozenset([start]), 0.0, [], "triplets", edges=[])
    return out[0].with_alternatives(out[1:])


def runs_decoded(hyps: Sequence[Hypothesis], encoding: TripletEncoding, start: str) -> Decoded:
    """Best hypothesis as a plan (alternatives after it); attention rows repeat over a run."""
    out = []
    memory = len(encoding.triplets)
    for h in hyps:
        idx = expand(h.tokens, encoding, start)
        behaviors, path = edge_plan(start, [encoding.edges[i] for i in idx])
        end = frozenset([path[-1]]) if path is not None else frozenset()
        per_step = step_rows(range(len(h.attention)), h.tokens, runs=True)  # row of each step
        attention = h.attention[per_step, :memory]
        choices = edge_choices(h.log_probs, memory, runs=True)[per_step]
        out.append(Decoded(behaviors, path, end, h.score, attention, "triplets", edges=idx,
                           choices=choices))
    if not out:
        return Decoded([], [start], frozenset([start]), 0.0, [], "triplets", edges=[])
    return out[0].with_alternatives(out[1:])
