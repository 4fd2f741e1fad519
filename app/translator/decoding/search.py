"""Greedy and beam search: two implementations of one decoding interface.

A model exposes one decoding step (:class:`StepFunction`): previous tokens in,
logits and attention out. The map constrains each pick through a hook
(:class:`~app.translator.decoding.constraints.Constraint`) whose allowed set
:func:`~app.translator.decoding.constraints.apply_mask` applies to the logits,
the one place a mask is applied. Training-time evaluation, the CLI and the
service all decode through :func:`make_search`.

Every tensor of a decoding state has the row (batch × beam) as its first
dimension, so that beam search can reorder it with one ``index_select``.

>>> import torch
>>> from app.translator.decoding.constraints import NoConstraint
>>> def step(state, prev, allowed):  # a toy model that prefers token 2, then stop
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

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from app.translator.decoding.constraints import NEG_INF, STOP, Constraint, apply_mask

__all__ = ["BeamPickFunction", "BeamRun", "BeamSearch", "GreedyRun", "GreedySearch",
           "Hypothesis", "PickFunction", "Search", "State", "StepFunction", "beam_pick",
           "greedy_pick", "make_search", "reorder_state", "select_state"]

State = dict[str, torch.Tensor]


@dataclass(frozen=True, eq=False)
class Hypothesis:
    """What a search found for one row: tokens without the stop symbol."""

    tokens: list[int]
    score: float
    attention: np.ndarray  # (steps, M), steps including the stop step if any
    log_probs: np.ndarray  # (steps, V) the masked log-probabilities at each step
    stopped: bool  # False when max_steps ran out before a stop
    # The two step histories stay arrays (views of the search's): they are read in bulk,
    # and a response rounds them as arrays rather than as lists of floats.

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Hypothesis):
            return NotImplemented
        return ((self.tokens, self.score, self.stopped)
                == (other.tokens, other.score, other.stopped)
                and np.array_equal(self.attention, other.attention)
                and np.array_equal(self.log_probs, other.log_probs))


class StepFunction(Protocol):
    """One decoder step: ``prev (R,)`` → ``logits (R, V)``, ``attention (R, M)``, new state.

    ``allowed (R, V)`` is the constraint's mask for this step; a step may leave the
    logits it disallows uncomputed (any value: the search masks them).
    """

    def __call__(self, state: State, prev: torch.Tensor, allowed: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor, State]: ...


Picked = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, State,
               Constraint]


def greedy_pick(step: StepFunction, state: State, constraint: Constraint, prev: torch.Tensor,
                done: torch.Tensor) -> Picked:
    """One step of greedy search for rows ``(n,)``: each row's most likely allowed token
    (stop once the row is ``done``), the log-probability it adds, the masked
    log-probabilities ``(n, V)``, the attention ``(n, M)``, the rows done after it, the new
    state and the constraint advanced by the token.

    Tensor math only, so that a compiled engine can export it whole around its own step
    (:mod:`app.translator.compiled_picks`).
    """
    allowed = constraint.allowed()  # (n, V)
    logits, attn, state = step(state, prev, allowed)  # (n, V), (n, M)
    logp = torch.log_softmax(apply_mask(logits, allowed), dim=-1)
    best, tok = logp.topk(1, dim=-1)  # (n, 1)
    tok = tok[:, 0].masked_fill(done, STOP)  # (n,); [:, 0], not squeeze: no If exported
    gain = best[:, 0].masked_fill(done, 0.0)
    return tok, gain, logp, attn, done | (tok == STOP), state, constraint.advance(tok)


@dataclass(frozen=True)
class GreedyRun:
    """``steps`` greedy steps one after another (:func:`greedy_pick`) in one call: the tokens
    ``(n, steps)``, the log-probability they add ``(n,)``, the masked log-probabilities
    ``(n, steps, V)`` and attention ``(n, steps, M)``, the rows done after the last step,
    the state and the constraint. A row done within the run picks stop for the rest of it.

    A compiled engine exports a run of a few steps whole
    (:mod:`app.translator.compiled_picks`), so that they are one session run.
    """

    steps: int = 1

    def __call__(self, step: StepFunction, state: State, constraint: Constraint,
                 prev: torch.Tensor, done: torch.Tensor) -> Picked:
        toks, gains, logps, attns = [], [], [], []
        for _ in range(self.steps):
            tok, gain, logp, attn, done, state, constraint = greedy_pick(
                step, state, constraint, prev, done)
            toks.append(tok)
            gains.append(gain)
            logps.append(logp)
            attns.append(attn)
            prev = tok
        return (torch.stack(toks, 1), torch.stack(gains, 1).sum(1), torch.stack(logps, 1),
                torch.stack(attns, 1), done, state, constraint)


BeamPicked = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor,
                   torch.Tensor, State, Constraint]


def beam_pick(step: StepFunction, state: State, constraint: Constraint, prev: torch.Tensor,
              done: torch.Tensor, scores: torch.Tensor) -> BeamPicked:
    """One step of beam search over ``rows * k`` hypotheses with ``scores (rows, k)``:
    the new ``scores``, each new hypothesis's source ``src (rows * k,)`` and token, the
    masked log-probabilities ``(rows * k, V)`` and attention of the sources, the rows done,
    the state the step replaced moved to the new hypotheses (the state it left as it was
    stays: it is the same in each beam of a row) and the constraint moved and advanced.

    A finished hypothesis only extends with stop, at no cost. Tensor math only, as
    :func:`greedy_pick`.
    """
    allowed = constraint.allowed()  # (R*k, V)
    logits, attn, new = step(state, prev, allowed)  # (R*k, V), (R*k, M)
    logp = torch.log_softmax(apply_mask(logits, allowed), dim=-1)
    v = logp.shape[1]
    forced = torch.where(torch.arange(v) == STOP, 0.0, NEG_INF)  # (V,) stop only
    logp = torch.where(done[:, None], forced[None], logp)  # (R*k, V)
    rows, k = scores.shape
    cand = (scores.reshape(-1, 1) + logp).reshape(rows, k * v)  # (R, k*V)
    scores, top = cand.topk(k, dim=1)  # (R, k)
    src = (torch.arange(rows)[:, None] * k + top // v).reshape(-1)  # (R*k,)
    tok = (top % v).reshape(-1)  # (R*k,)
    return (scores, src, tok, logp.index_select(0, src), attn.index_select(0, src),
            done.index_select(0, src) | (tok == STOP), reorder_state(new, src, state),
            constraint.reorder(src).advance(tok))


@dataclass(frozen=True)
class BeamRun:
    """``steps`` beam steps one after another (:func:`beam_pick`) in one call: the scores
    after the last, each step's sources and tokens ``(n, steps)``, masked log-probabilities
    ``(n, steps, V)`` and attention ``(n, steps, M)``, the rows done after the last step,
    the state and the constraint. A hypothesis done within the run extends with stop for
    the rest of it, at no cost. A compiled engine exports a run whole, as it does a
    :class:`GreedyRun`.
    """

    steps: int = 1

    def __call__(self, step: StepFunction, state: State, constraint: Constraint,
                 prev: torch.Tensor, done: torch.Tensor, scores: torch.Tensor
                 ) -> BeamPicked:
        srcs, toks, logps, attns = [], [], [], []
        for _ in range(self.steps):
            scores, src, tok, logp, attn, done, state, constraint = beam_pick(
                step, state, constraint, prev, done, scores)
            srcs.append(src)
            toks.append(tok)
            logps.append(logp)
            attns.append(attn)
            prev = tok
        return (scores, torch.stack(srcs, 1), torch.stack(toks, 1), torch.stack(logps, 1),
                torch.stack(attns, 1), done, state, constraint)


class BeamPickFunction(Protocol):
    """A :class:`BeamRun`, or the same run compiled around ``step``."""

    @property
    def steps(self) -> int: ...

    def __call__(self, step: StepFunction, state: State, constraint: Constraint,
                 prev: torch.Tensor, done: torch.Tensor, scores: torch.Tensor
                 ) -> BeamPicked: ...


class PickFunction(Protocol):
    """A :class:`GreedyRun`, or the same run compiled around ``step``."""

    @property
    def steps(self) -> int: ...

    def __call__(self, step: StepFunction, state: State, constraint: Constraint,
                 prev: torch.Tensor, done: torch.Tensor) -> Picked: ...


SHRINK = 4  # greedy search drops stopped rows once 1/SHRINK of its batch has stopped


def select_state(state: State, index: torch.Tensor) -> State:
    return {k: v.index_select(0, index) for k, v in state.items()}


def reorder_state(state: State, index: torch.Tensor, shared: State) -> State:
    """:func:`select_state` for a beam's ``index``, which moves hypotheses only among the
    rows of one instruction: a tensor still in ``shared`` (the state before the step, whose
    read-only part is the same in each beam of a row) needs no moving."""
    return {k: v if v is shared.get(k) else v.index_select(0, index)
            for k, v in state.items()}


def _widen(t: torch.Tensor, live: torch.Tensor | None, rows: int, fill: float) -> torch.Tensor:
    """The ``live`` rows' values ``t (n, ...)`` as ``(rows, ...)``, ``fill`` elsewhere."""
    if live is None:
        return t
    return t.new_full((rows, *t.shape[1:]), fill).index_copy_(0, live, t)


class Search(Protocol):
    def search(self, step: StepFunction, state: State, constraint: Constraint, *, rows: int,
               max_steps: int = 30, start_token: int = 0) -> list[list[Hypothesis]]: ...


def _cut(tokens: list[int], attn: np.ndarray, logp: np.ndarray, score: float
         ) -> Hypothesis:
    """Cut a token history at its first stop symbol (kept in attention, dropped in tokens)."""
    if STOP in tokens:
        n = tokens.index(STOP)
        return Hypothesis(tokens[:n], score, attn[: n + 1], logp[: n + 1], True)
    return Hypothesis(tokens, score, attn, logp, False)


class GreedySearch:
    """Pick the most likely allowed token at each step, ``pick.steps`` steps a call.

    Rows that stopped leave the batch once a quarter of it has (:data:`SHRINK`), so
    that the model steps only the rows still planning; a row's history ends at its
    stop anyway (:func:`_cut`). Where a run would pass ``max_steps``, the last steps
    go one at a time.
    """

    def __init__(self, pick: PickFunction = GreedyRun()):
        self.pick = pick

    def search(self, step: StepFunction, state: State, constraint: Constraint, *, rows: int,
               max_steps: int = 30, start_token: int = 0) -> list[list[Hypothesis]]:
        live: torch.Tensor | None = None  # the batch's rows among all rows; None: all
        prev = torch.full((rows,), start_token, dtype=torch.long)
        done = torch.zeros(rows, dtype=torch.bool)
        score = torch.zeros(rows)
        toks: list[torch.Tensor] = []
        attns: list[torch.Tensor] = []
        logps: list[torch.Tensor] = []
        taken = 0
        while taken < max_steps:
            pick = self.pick if taken + self.pick.steps <= max_steps else GreedyRun()
            tok, gain, logp, attn, done, state, constraint = pick(
                step, state, constraint, prev, done)  # (n, s) tokens, (n, s, ...) the rest
            taken += tok.shape[1]
            score = score + gain if live is None else score.index_add(0, live, gain)
            toks.append(_widen(tok, live, rows, STOP))
            attns.append(_widen(attn, live, rows, 0.0))
            logps.append(_widen(logp, live, rows, NEG_INF))
            stopped = int(done.sum())
            if stopped == done.shape[0]:
                break
            prev = tok[:, -1]
            if stopped >= max(1, done.shape[0] // SHRINK):
                keep = (~done).nonzero().flatten()
                live = keep if live is None else live.index_select(0, keep)
                state, constraint = select_state(state, keep), constraint.select(keep)
                prev, done = prev.index_select(0, keep), done.index_select(0, keep)
        tok_hist = torch.cat(toks, 1).tolist()  # (R, S)
        att_hist = torch.cat(attns, 1).detach().numpy()  # (R, S, M)
        lp_hist = torch.cat(logps, 1).detach().numpy()  # (R, S, V)
        return [[_cut(tok_hist[r], att_hist[r], lp_hist[r], float(score[r]))]
                for r in range(rows)]


class BeamSearch:
    """Keep the ``beam_size`` best partial plans; finished ones only extend with stop (cost
    0). ``pick.steps`` steps a call; where a run would pass ``max_steps``, the last steps go
    one at a time."""

    def __init__(self, beam_size: int, pick: BeamPickFunction = BeamRun()):
        if beam_size < 1:
            raise ValueError(f"beam_size must be >= 1, got {beam_size}")
        self.beam_size = beam_size
        self.pick = pick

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
        steps: list[tuple[torch.Tensor, ...]] = []  # (src, tok, attention, log-probs) a step
        while len(steps) < max_steps:
            pick = self.pick if len(steps) + self.pick.steps <= max_steps else BeamRun()
            scores, src, tok, lp, a, done, state, constraint = pick(
                step, state, constraint, prev, done, scores)  # (n, s) sources, tokens, ...
            steps += [(src[:, t], tok[:, t], a[:, t], lp[:, t]) for t in range(tok.shape[1])]
            prev = tok[:, -1]
            if bool(done.all()):
                break
        toks, attns, logps = _histories(steps)
        tok_l, att_l, lp_l = toks.tolist(), attns.detach().numpy(), logps.detach().numpy()
        flat_scores = scores.reshape(-1).tolist()
        out: list[list[Hypothesis]] = []
        for r in range(rows):
            hyps = [_cut(tok_l[i], att_l[i], lp_l[i], flat_scores[i])
                    for i in range(r * k, (r + 1) * k) if flat_scores[i] > NEG_INF / 2]
            out.append(hyps)
        return out


def _histories(steps: list[tuple[torch.Tensor, ...]]) -> tuple[torch.Tensor, ...]:
    """Each final hypothesis's tokens ``(R*k, S)``, attention ``(R*k, S, M)`` and
    log-probabilities ``(R*k, S, V)``, followed back through the steps' sources (once at
    the end, rather than moving every history at every step)."""
    here = torch.arange(steps[-1][0].shape[0])
    back: list[tuple[torch.Tensor, ...]] = []
    for src, *values in reversed(steps):
        back.append(tuple(v.index_select(0, here) for v in values))
        here = src.index_select(0, here)
    return tuple(torch.stack(column[::-1], 1) for column in zip(*back, strict=True))


def make_search(beam_size: int, pick: PickFunction | None = None,
                beam: BeamPickFunction | None = None) -> Search:
    """Greedy for beam 1 is the same search as a beam of one; keep the cheaper one.
    ``pick`` and ``beam`` are the runs to use (:class:`GreedyRun` and :class:`BeamRun`
    unless compiled ones)."""
    if beam_size == 1:
        return GreedySearch(pick or GreedyRun())
    return BeamSearch(beam_size, beam or BeamRun())
