"""The cf-run tokens of the edge pointer, as plain integers (torch-free).

Tokens of a row with L triplets: 0 is stop, ``1 + e * RUN_CHOICES + k`` is
"k loops of the current node's ``cf``, then edge e" (see
:mod:`app.translator.decoding.runs`).

>>> token(edge=2, run=3), split_token(token(edge=2, run=3))
(16, (2, 3))
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

import numpy as np

from app.graph.triplets import TripletEncoding

__all__ = ["MAX_RUN", "RUN_CHOICES", "edge_choices", "expand", "split_token", "step_rows",
           "token"]

T = TypeVar("T")

MAX_RUN = 5  # the longest run of cf in the dataset
RUN_CHOICES = MAX_RUN + 1


def token(*, edge: int, run: int) -> int:
    return 1 + edge * RUN_CHOICES + run


def split_token(tok: int) -> tuple[int, int]:
    """(edge, run) of a non-stop token."""
    return (tok - 1) // RUN_CHOICES, (tok - 1) % RUN_CHOICES


def edge_choices(log_probs: Sequence[Sequence[float]] | np.ndarray, triplets: int, *,
                 runs: bool) -> np.ndarray:
    """The probability that each step takes each of a row's ``triplets`` edges ``(S,
    triplets)``, from the
    steps' masked log-probabilities over tokens ``(S, V)`` (stop first, then ``1 + e *
    RUN_CHOICES + k`` with runs, ``1 + e`` without): a run's mass goes to the edge that
    ends it, and stop's to none.

    >>> import math
    >>> row = [math.log(0.1)] + [math.log(0.3), math.log(0.1)] + [-1e9] * 4 + [math.log(0.5)]
    >>> edge_choices([row + [-1e9] * 5], 2, runs=True).round(3).tolist()
    [[0.4, 0.5]]
    >>> edge_choices([], 2, runs=False).shape
    (0, 2)
    """
    if not len(log_probs):  # no steps (a reshape of nothing cannot find its width)
        return np.zeros((0, triplets))
    width = RUN_CHOICES if runs else 1
    steps = np.asarray(log_probs, dtype=np.float64).reshape(len(log_probs), -1)
    p = np.exp(steps[:, 1: 1 + triplets * width])
    return p.reshape(len(steps), triplets, width).sum(2)  # (S, triplets)


def step_rows(rows: Sequence[T], tokens: Sequence[int], *, runs: bool) -> list[T]:
    """Rows kept per decoding step (attention, choices) spelled out per plan step: with runs,
    a token's row repeats for each of its cf loops and for the edge after them; the rows
    past the tokens (the stop step) follow as they are.

    >>> step_rows(["a", "b", "stop"], [token(edge=0, run=2), token(edge=1, run=0)], runs=True)
    ['a', 'a', 'a', 'b', 'stop']
    """
    out: list[T] = []
    for row, tok in zip(rows, tokens, strict=False):
        out.extend([row] * (1 + split_token(tok)[1] if runs else 1))
    out.extend(rows[len(tokens):])
    return out


def expand(tokens: list[int], encoding: TripletEncoding, start: str) -> list[int]:
    """The triplet index of every step (loops spelled out) for a token sequence."""
    loop_at = {t.source: i for i, t in enumerate(encoding.triplets)
               if t.edge.behavior == "cf" and t.source == t.target}
    here, out = start, []
    for tok in tokens:
        if tok <= 0:
            break
        edge, run = split_token(tok)
        if edge >= len(encoding.triplets):
            break
        if run:
            out.extend([loop_at[here]] * run)
        out.append(edge)
        here = encoding.triplets[edge].target
    return out
