"""The Baseline's path verification (Sec. 6.2): make a behavior sequence executable.

Depth-first search for a route in the graph that matches the predicted
behaviors. If none matches, up to ``max_changes`` behaviors are substituted
(the length of the plan is kept). Search order, which decides between fixes:

1. fewer changes first (iterative deepening: 0, 1, 2, 3 changes);
2. positions left to right; at each position the predicted behavior first, then
   the other behaviors possible from the nodes reached so far, most likely first
   under the decoder's log-probabilities at that step (alphabetical without them).

The search follows the SET of nodes the prefix may have reached, so that it
also works on place-level maps where one behavior can lead to several places.
Failed (position, node set, budget) states are memoised.

>>> from app.maps import NavMap
>>> from app.graph.behavioral import BehavioralGraph
>>> m = NavMap.model_validate({"id": "t", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"},
...     {"id": "C-2", "type": "corridor"}, {"id": "R-1", "type": "room"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
...               {"source": "C-1", "behavior": "lt", "target": "C-2"},
...               {"source": "C-2", "behavior": "iol", "target": "R-1"}]})
>>> verify_plan(BehavioralGraph(m), "O-1", ["oor", "rt", "iol"])
Verified(behaviors=['oor', 'lt', 'iol'], changed=1, valid=True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.graph.behavioral import BehavioralGraph
from app.translator.decoding.constraints import BEHAVIOR_INDEX

__all__ = ["Verified", "verify_plan"]


@dataclass(frozen=True)
class Verified:
    behaviors: list[str]
    changed: int  # how many behaviors were substituted
    valid: bool  # False when no executable plan was found within the budget


def _step(graph: BehavioralGraph, nodes: frozenset[str], behavior: str) -> frozenset[str]:
    return frozenset(t for n in nodes for t in graph.successors(n, behavior))


def verify_plan(graph: BehavioralGraph, start: str, behaviors: Sequence[str], *,
                log_probs: Sequence[Sequence[float]] | np.ndarray | None = None,
                max_changes: int = 3) -> Verified:
    """The executable plan closest to ``behaviors``, or ``behaviors`` unchanged if none."""
    graph.require(start)
    plan = list(behaviors)
    n = len(plan)
    failed: set[tuple[int, frozenset[str], int]] = set()

    def options(i: int, nodes: frozenset[str]) -> list[str]:
        possible = sorted({b for node in nodes for b in graph.valid_behaviors(node)})
        others = [b for b in possible if b != plan[i]]
        if log_probs is not None and i < len(log_probs):
            row = log_probs[i]
            others.sort(key=lambda b: -row[BEHAVIOR_INDEX[b]])
        return others

    def dfs(i: int, nodes: frozenset[str], budget: int, out: list[str]) -> bool:
        if i == n:
            return True
        key = (i, nodes, budget)
        if key in failed:
            return False
        nxt = _step(graph, nodes, plan[i])
        if nxt:
            out.append(plan[i])
            if dfs(i + 1, nxt, budget, out):
                return True
            out.pop()
        if budget > 0:
            for b in options(i, nodes):
                out.append(b)
                if dfs(i + 1, _step(graph, nodes, b), budget - 1, out):
                    return True
                out.pop()
        failed.add(key)
        return False

    for budget in range(max_changes + 1):
        found: list[str] = []
        if dfs(0, frozenset([start]), budget, found):
            changed = sum(a != b for a, b in zip(found, plan, strict=True))
            return Verified(found, changed, True)
    return Verified(plan, 0, False)
