"""From decoded tokens to node paths, on fine-grained and on place-level maps.

A behavior-only plan fixes its node path on a fine-grained map. On a
place-level map one behavior may lead to several places, so the plan ends in a
SET of nodes; :func:`most_likely_path` then picks the path whose edges the
decoder attended to most (a Viterbi search over ``log attention``).

>>> from app.maps import NavMap
>>> from app.graph.behavioral import BehavioralGraph
>>> m = NavMap.model_validate({"id": "t", "nodes": [
...     {"id": "C-1", "type": "corridor"}, {"id": "R-1", "type": "room"},
...     {"id": "R-2", "type": "room"}],
...     "edges": [{"source": "C-1", "behavior": "iol", "target": "R-1"},
...               {"source": "C-1", "behavior": "iol", "target": "R-2"}]})
>>> g = BehavioralGraph(m)
>>> path, end = plan_nodes(g, "C-1", ["iol"])
>>> path, sorted(end)
(None, ['R-1', 'R-2'])
>>> triplets = [("C-1", "iol", "R-1"), ("C-1", "iol", "R-2")]
>>> most_likely_path(g, "C-1", ["iol"], [[0.2, 0.8]], triplets)
['C-1', 'R-2']
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from app.graph.behavioral import BehavioralGraph
from app.translator.decoding.constraints import OUTPUT_VOCAB
from app.translator.decoding.decoded import Decoded
from app.translator.decoding.search import Hypothesis
from app.translator.decoding.verify import verify_plan
from app.translator.plans import Rows

__all__ = ["behavior_decoded", "most_likely_path", "plan_nodes"]

EPS = 1e-9


def plan_nodes(graph: BehavioralGraph, start: str, behaviors: Sequence[str]
               ) -> tuple[list[str] | None, frozenset[str]]:
    """The node path if the behaviors fix it, and the set of nodes the plan may end at."""
    end = graph.reachable_sets(start, behaviors)[-1]
    if not end:
        return None, frozenset()
    paths = graph.paths(start, behaviors, limit=2)
    return (paths[0] if len(paths) == 1 else None), end


def most_likely_path(graph: BehavioralGraph, start: str, behaviors: Sequence[str],
                     attention: Rows,
                     triplets: Sequence[tuple[str, str, str]]) -> list[str] | None:
    """The consistent path maximising the summed log attention on its edges.

    ``attention[t]`` is step ``t``'s distribution over ``triplets`` (source,
    behavior, target), in the model's input order. Ties go to the
    alphabetically first node. Returns None when the behaviors cannot run.
    """
    index: dict[tuple[str, str, str], int] = {}
    for i, (src, beh, dst) in enumerate(triplets):
        index.setdefault((src, beh, dst), i)

    def weight(step: int, edge: tuple[str, str, str]) -> float:
        col = index.get(edge)
        row = attention[step] if step < len(attention) else []
        p = row[col] if col is not None and col < len(row) else 0.0
        return math.log(p + EPS)

    best: dict[str, float] = {start: 0.0}
    back: list[dict[str, str]] = []
    for t, b in enumerate(behaviors):
        nxt: dict[str, float] = {}
        came: dict[str, str] = {}
        for node in sorted(best):
            for target in graph.successors(node, b):
                s = best[node] + weight(t, (node, b, target))
                if target not in nxt or s > nxt[target]:
                    nxt[target], came[target] = s, node
        if not nxt:
            return None
        best = nxt
        back.append(came)
    node = max(sorted(best), key=lambda n: best[n])
    path = [node]
    for came in reversed(back):
        node = came[node]
        path.append(node)
    return path[::-1]


def behavior_decoded(hyps: Sequence[Hypothesis], graph: BehavioralGraph, start: str, *,
                     memory: int, attends_to: str = "triplets",
                     verify_changes: int | None = None) -> Decoded:
    """The best hypothesis of a behavior decoder as a plan, the others as alternatives.

    ``memory`` trims attention rows to the row's true length. With
    ``verify_changes`` the Baseline's DFS verification repairs each plan; the
    score stays the decoder's score of what it predicted.
    """
    out = []
    for h in hyps:
        behaviors = [OUTPUT_VOCAB[i] for i in h.tokens]
        changed = 0
        if verify_changes is not None:
            fixed = verify_plan(graph, start, behaviors, log_probs=h.log_probs,
                                max_changes=verify_changes)
            behaviors, changed = fixed.behaviors, fixed.changed
        path, end = plan_nodes(graph, start, behaviors)
        attention = h.attention[:, :memory]
        out.append(Decoded(behaviors, path, end, h.score, attention, attends_to, changed=changed))
    if not out:
        return Decoded([], [start], frozenset([start]), 0.0, [], attends_to)
    return out[0].with_alternatives(out[1:])


