"""Following a behavior-only plan: where it can lead, how many ways, and why it fails.

On a place-level map one behavior may lead to several places, so a plan of
behaviors describes a set of node paths. :func:`trace_behaviors` returns the
reachable sets after each step, or raises :class:`PlanError` naming the first
step that no consistent path can take.

>>> from app.maps import NavMap
>>> m = NavMap.model_validate({"id": "tiny", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"},
...     {"id": "R-1", "type": "room"}, {"id": "R-2", "type": "room"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
...               {"source": "C-1", "behavior": "cf", "target": "C-1"},
...               {"source": "C-1", "behavior": "iol", "target": "R-1"},
...               {"source": "C-1", "behavior": "iol", "target": "R-2"}]})
>>> g = BehavioralGraph(m)
>>> [sorted(s) for s in trace_behaviors(g, "O-1", ["oor", "cf", "iol"])]
[['O-1'], ['C-1'], ['C-1'], ['R-1', 'R-2']]
>>> count_paths(g, "O-1", ["oor", "cf", "iol"])
2
>>> trace_behaviors(g, "O-1", ["oor", "lt"])
Traceback (most recent call last):
...
app.graph.behavioral.PlanError: step 1: 'lt' is not possible at C-1 (valid: cf, iol)
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from app.graph.behavioral import BehavioralGraph, PlanError
from app.maps.schema import BEHAVIORS

__all__ = ["count_paths", "parse_behaviors", "trace_behaviors"]


def parse_behaviors(text: str) -> list[str]:
    """Split ``"oor cf lt"`` (spaces or commas) into behaviors; raise on an unknown one.

    >>> parse_behaviors("oor, cf  lt")
    ['oor', 'cf', 'lt']
    """
    tokens = [t for t in text.replace(",", " ").split() if t]
    for i, token in enumerate(tokens):
        if token not in BEHAVIORS:
            raise PlanError(i, f"unknown behavior {token!r} (expected one of "
                            f"{', '.join(BEHAVIORS)})")
    return tokens


def trace_behaviors(graph: BehavioralGraph, start: str, behaviors: Sequence[str]
                    ) -> list[frozenset[str]]:
    """Reachable node sets after each prefix of ``behaviors`` (start first).

    Raises :class:`~app.graph.behavioral.UnknownNode` for an unknown start and
    :class:`PlanError` for the first step that leaves no node to continue from.
    """
    graph.require(start)
    sets = graph.reachable_sets(start, behaviors)
    for i, behavior in enumerate(behaviors):
        if sets[i + 1]:
            continue
        if behavior not in BEHAVIORS:
            raise PlanError(i, f"unknown behavior {behavior!r} (expected one of "
                            f"{', '.join(BEHAVIORS)})")
        here = sorted(sets[i])
        valid = sorted({b for n in here for b in graph.valid_behaviors(n)})
        where = f"at {here[0]}" if len(here) == 1 else f"at any of {', '.join(here)}"
        raise PlanError(i, f"'{behavior}' is not possible {where} "
                        f"(valid: {', '.join(valid) or 'none'})")
    return sets


def count_paths(graph: BehavioralGraph, start: str, behaviors: Sequence[str]) -> int:
    """How many node paths are consistent with ``behaviors`` (exact; 0 if none)."""
    graph.require(start)
    counts: Counter[str] = Counter({start: 1})
    for behavior in behaviors:
        nxt: Counter[str] = Counter()
        for node, n in counts.items():
            for target in graph.successors(node, behavior):
                nxt[target] += n
        counts = nxt
        if not counts:
            return 0
    return sum(counts.values())
