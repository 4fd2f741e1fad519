"""Chained examples: two routes of one map joined where the first ends and the second starts.

Every route of the dataset runs from one room to another without stopping on the way,
so a model trained on it only ever enters a room as its last step. People's directions
are not like that: "stop at the kitchen first, then come back out and ...". A chained
example joins two examples ``a`` and ``b`` of the same map where ``b`` starts in the
room ``a`` ends in: its instruction is ``a``'s followed by ``b``'s, its plan ``a``'s
steps then ``b``'s. The result is a route that enters a room and leaves it again, and
that is usually not the shortest way to its goal, described in the dataset's own words.

The pairs are drawn with a seeded generator, so a training run's data is reproducible.

>>> from app.graph.behavioral import Step
>>> a = Example("train", 0, "m", "O-1", "go to the kitchen.", (Step("oor", "C-0"),
...             Step("iol", "K-0")))
>>> b = Example("train", 1, "m", "K-0", "then office 2.", (Step("oor", "C-0"),
...             Step("ior", "O-2")))
>>> [(c.start, c.instruction, c.goal) for c in chain_examples([a, b], 5, seed=0)]
[('O-1', 'go to the kitchen. then office 2.', 'O-2')]
"""

from __future__ import annotations

import random
from collections import defaultdict
from collections.abc import Sequence

from app.data.dataset import Example

__all__ = ["CHAINED_SPLIT", "chain_examples"]

CHAINED_SPLIT = "chained"  # the split name chained examples carry


def chain_examples(examples: Sequence[Example], count: int, *, seed: int,
                   max_words: int | None = None) -> list[Example]:
    """Up to ``count`` distinct chained pairs of ``examples``, drawn with ``seed``.

    A pair ``(a, b)`` qualifies when both lie on one map, ``b`` starts where ``a``'s
    plan ends, ``a`` has steps, and ``a`` is not ``b``. With ``max_words``, pairs whose
    joined instruction has more whitespace-separated words are left out (a model would
    see it truncated). Fewer than ``count`` come back when fewer pairs qualify.
    """
    if count < 0:
        raise ValueError(f"count must be 0 or more, not {count}")
    starting: dict[tuple[str, str], list[int]] = defaultdict(list)
    for i, ex in enumerate(examples):
        starting[ex.map_id, ex.start].append(i)
    words = [len(ex.instruction.split()) for ex in examples]
    pairs = [(i, j) for i, a in enumerate(examples) if a.plan
             for j in starting.get((a.map_id, a.goal), ()) if j != i
             and (max_words is None or words[i] + words[j] <= max_words)]
    rng = random.Random(seed)
    chosen = rng.sample(pairs, min(count, len(pairs)))
    out = []
    for n, (i, j) in enumerate(chosen):
        a, b = examples[i], examples[j]
        out.append(Example(CHAINED_SPLIT, n, a.map_id, a.start,
                           f"{a.instruction.rstrip()} {b.instruction.lstrip()}",
                           a.plan + b.plan))
    return out
