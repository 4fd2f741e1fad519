"""The cf-run tokens of the edge pointer, as plain integers (torch-free).

Tokens of a row with L triplets: 0 is stop, ``1 + e * RUN_CHOICES + k`` is
"k loops of the current node's ``cf``, then edge e" (see
:mod:`app.translator.cfruns`).

>>> token(edge=2, run=3), split_token(token(edge=2, run=3))
(16, (2, 3))
"""

from __future__ import annotations

from app.graph.triplets import TripletEncoding

__all__ = ["MAX_RUN", "RUN_CHOICES", "expand", "split_token", "token"]

MAX_RUN = 5  # the longest run of cf in the dataset
RUN_CHOICES = MAX_RUN + 1


def token(*, edge: int, run: int) -> int:
    return 1 + edge * RUN_CHOICES + run


def split_token(tok: int) -> tuple[int, int]:
    """(edge, run) of a non-stop token."""
    return (tok - 1) // RUN_CHOICES, (tok - 1) % RUN_CHOICES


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
