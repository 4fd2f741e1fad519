"""Greedy and beam search: two implementations of one decoding interface.

A model exposes one decoding step (:class:`StepFunction`): previous tokens in,
logits and attention out. The graph constraint of Eq. 8 is a hook
(:class:`Constraint`) whose allowed set is applied to the logits in one place,
:func:`apply_mask`, with one constant, ``NEG_INF``. The stop symbol (token 0)
is always allowed, so no row is ever fully masked.

Every tensor of a decoding state has the row (batch × beam) as its first
dimension, so that beam search can reorder it with one ``index_select``.

>>> import torch
>>> def step(state, prev):  # a toy model that prefers token 2, then stop
...     logits = torch.tensor([[0.0, 1.0, 2.0]]).repeat(prev.shape[0], 1)
...     logits[:, 0] += 3.0 * (prev == 2).float()
...     logits[:, 2] += 1.0 * (prev == 1).float()
...     return logits, torch.ones(prev.shape[0], 1), state
>>> [h.tokens for h in GreedySearch().search(step, {}, NoConstraint(3, 1), rows=1)[0]]
[[2]]
>>> [h.tokens for h in BeamSearch(2).search(step, {}, NoConstraint(3, 1), rows=1)[0]]
[[2], [1, 2]]
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

import torch

from app.translator.decoding.constraints import (
    NEG_INF,
    STOP,
    GraphTensors,
    behavior_mask,
    edge_mask,
)

__all__ = [
    "BeamSearch",
    "BehaviorConstraint",
    "Constraint",
    "Decoded",
    "EdgeConstraint",
    "GreedySearch",
    "Hypothesis",
    "NoConstraint",
    "Search",
    "StepFunction",
    "apply_mask",
    "make_search",
    "select_graph_rows",
    "select_state",
]

State = dict[str, torch.Tensor]


@dataclass(frozen=True)
class Decoded:
    """One decoded plan for one input row."""

    behaviors: list[str]
    path: list[str] | None  # start first, one node per behavior; None unless unique
    end_nodes: frozenset[str]  # where the plan may end; empty when it cannot run
    score: float  # log-probability under the (masked) model
    attention: list[list[float]]  # one row per decoding step (stop step included)
    attends_to: str = "triplets"  # "triplets" (the row's, in input order) or "words"
    alternatives: list[Decoded] = field(default_factory=list)  # n-best after this one
    edges: list[int] | None = None  # edge decoders: the row's triplet index of each step
    changed: int = 0  # behaviors changed by the baseline's path verification
    # edge decoders: per step (as attention), the probability of each triplet being taken
    choices: list[list[float]] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return bool(self.end_nodes)

    def with_alternatives(self, others: list[Decoded]) -> Decoded:
        return replace(self, alternatives=others)


@dataclass(frozen=True)
class Hypothesis:
    """What a search found for one row: tokens without the stop symbol."""

    tokens: list[int]
    score: float
    attention: list[list[float]]  # (steps, M), steps including the stop step if any
    log_probs: list[list[float]]  # (steps, V) the masked log-probabilities at each step
    stopped: bool  # False when max_steps ran out before a stop


class StepFunction(Protocol):
    """One decoder step: ``prev (R,)`` → ``logits (R, V)``, ``attention (R, M)``, new state."""

    def __call__(self, state: State, prev: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor, State]: ...


class Constraint(Protocol):
    """The mask hook. ``allowed`` must keep the stop symbol allowed in every row."""

    def allowed(self) -> torch.Tensor:  # (R, V) bool
        ...

    def advance(self, tokens: torch.Tensor) -> Constraint:  # tokens (R,)
        ...

    def select(self, index: torch.Tensor) -> Constraint:  # keep/reorder rows
        ...


def apply_mask(logits: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
    """Eq. 8: add ``NEG_INF`` to every disallowed logit. The one place a mask is applied."""
    return logits + (~allowed).to(logits.dtype) * NEG_INF  # (R, V)


def select_state(state: State, index: torch.Tensor) -> State:
    return {k: v.index_select(0, index) for k, v in state.items()}


def select_graph_rows(gt: GraphTensors, index: torch.Tensor) -> GraphTensors:
    rows = index.tolist()
    return GraphTensors(gt.src.index_select(0, index), gt.beh.index_select(0, index),
                        gt.dst.index_select(0, index), gt.num_nodes,
                        [gt.node_index[r] for r in rows], [gt.edges[r] for r in rows])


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
        return BehaviorConstraint(select_graph_rows(self.gt, index),
                                  self.node_sets.index_select(0, index))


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
        return EdgeConstraint(select_graph_rows(self.gt, index),
                              self.current.index_select(0, index))


class Search(Protocol):
    def search(self, step: StepFunction, state: State, constraint: Constraint, *, rows: int,
               max_steps: int = 30, start_token: int = 0) -> list[list[Hypothesis]]: ...


def _cut(tokens: list[int], attn: list[list[float]], logp: list[list[float]], score: float
         ) -> Hypothesis:
    """Cut a token history at its first stop symbol (kept in attention, dropped in tokens)."""
    if STOP in tokens:
        n = tokens.index(STOP)
        return Hypothesis(tokens[:n], score, attn[: n + 1], logp[: n + 1], True)
    return Hypothesis(tokens, score, attn, logp, False)


class GreedySearch:
    """Pick the most likely allowed token at each step."""

    def search(self, step: StepFunction, state: State, constraint: Constraint, *, rows: int,
               max_steps: int = 30, start_token: int = 0) -> list[list[Hypothesis]]:
        prev = torch.full((rows,), start_token, dtype=torch.long)
        done = torch.zeros(rows, dtype=torch.bool)
        score = torch.zeros(rows)
        toks: list[torch.Tensor] = []
        attns: list[torch.Tensor] = []
        logps: list[torch.Tensor] = []
        for _ in range(max_steps):
            logits, attn, state = step(state, prev)  # (R, V), (R, M)
            logp = torch.log_softmax(apply_mask(logits, constraint.allowed()), dim=-1)
            best, tok = logp.topk(1, dim=-1)  # (R, 1)
            tok = tok.squeeze(1).masked_fill(done, STOP)  # (R,)
            score = score + best.squeeze(1).masked_fill(done, 0.0)
            toks.append(tok)
            attns.append(attn)
            logps.append(logp)
            done = done | (tok == STOP)
            constraint = constraint.advance(tok)
            prev = tok
            if bool(done.all()):
                break
        tok_hist = torch.stack(toks, 1).tolist()  # (R, S)
        att_hist = torch.stack(attns, 1).tolist()  # (R, S, M)
        lp_hist = torch.stack(logps, 1).tolist()  # (R, S, V)
        return [[_cut(tok_hist[r], att_hist[r], lp_hist[r], float(score[r]))]
                for r in range(rows)]


class BeamSearch:
    """Keep the ``beam_size`` best partial plans; finished ones only extend with stop (cost 0)."""

    def __init__(self, beam_size: int):
        if beam_size < 1:
            raise ValueError(f"beam_size must be >= 1, got {beam_size}")
        self.beam_size = beam_size

    def search(self, step: StepFunction, state: State, constraint: Constraint, *, rows: int,
               max_steps: int = 30, start_token: int = 0) -> list[list[Hypothesis]]:
        k = self.beam_size
        index = torch.arange(rows).repeat_interleave(k)  # (R*k,)
        state = select_state(state, index)
        constraint = constraint.select(index)
        scores = torch.full((rows, k), NEG_INF * 1e3)
        scores[:, 0] = 0.0  # only the first beam is live at the first step
        done = torch.zeros(rows * k, dtype=torch.bool)
        prev = torch.full((rows * k,), start_token, dtype=torch.long)
        toks = torch.zeros(rows * k, 0, dtype=torch.long)
        attns: torch.Tensor | None = None
        logps: torch.Tensor | None = None
        for _ in range(max_steps):
            logits, attn, state = step(state, prev)  # (R*k, V), (R*k, M)
            logp = torch.log_softmax(apply_mask(logits, constraint.allowed()), dim=-1)
            forced = torch.full_like(logp, NEG_INF)
            forced[:, STOP] = 0.0
            logp = torch.where(done[:, None], forced, logp)  # (R*k, V)
            v = logp.shape[1]
            cand = (scores.reshape(-1, 1) + logp).reshape(rows, k * v)  # (R, k*V)
            scores, top = cand.topk(k, dim=1)  # (R, k)
            src = (torch.arange(rows)[:, None] * k + top // v).reshape(-1)  # (R*k,)
            tok = (top % v).reshape(-1)  # (R*k,)
            state = select_state(state, src)
            constraint = constraint.select(src).advance(tok)
            toks = torch.cat([toks.index_select(0, src), tok[:, None]], 1)  # (R*k, t)
            a, lp = attn.index_select(0, src)[:, None], logp.index_select(0, src)[:, None]
            attns = a if attns is None else torch.cat([attns.index_select(0, src), a], 1)
            logps = lp if logps is None else torch.cat([logps.index_select(0, src), lp], 1)
            done = done.index_select(0, src) | (tok == STOP)
            prev = tok
            if bool(done.all()):
                break
        assert attns is not None and logps is not None
        tok_l, att_l, lp_l = toks.tolist(), attns.tolist(), logps.tolist()
        flat_scores = scores.reshape(-1).tolist()
        out: list[list[Hypothesis]] = []
        for r in range(rows):
            hyps = [_cut(tok_l[i], att_l[i], lp_l[i], flat_scores[i])
                    for i in range(r * k, (r + 1) * k) if flat_scores[i] > NEG_INF / 2]
            out.append(hyps)
        return out


def make_search(beam_size: int) -> Search:
    """Greedy for beam 1 is the same search as a beam of one; keep the cheaper one."""
    return GreedySearch() if beam_size == 1 else BeamSearch(beam_size)
