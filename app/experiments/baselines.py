"""Two plan baselines on fine-grained maps: a goal, then the shortest path to it.

On a fine-grained map a goal fixes the plan almost always: the gold route is the
shortest path from start to goal (fewest steps, then fewest turns) in nearly every
example. So two baselines bound what a translator adds:

- *named goal*: the last place the instruction names by type and number ("office
  5", "room-8") that the map has, then the shortest path; no plan when none is named;
- *gold goal*: the gold goal, then the shortest path; the ceiling of any model that
  only finds the goal.

>>> from app.maps import NavMap
>>> g = BehavioralGraph(NavMap.model_validate({"id": "t", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "O-2", "type": "office"},
...     {"id": "C-1@0:E", "type": "corridor", "place": "C-1"},
...     {"id": "C-1@1:E", "type": "corridor", "place": "C-1"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1@0:E"},
...               {"source": "C-1@0:E", "behavior": "cf", "target": "C-1@1:E"},
...               {"source": "C-1@1:E", "behavior": "iol", "target": "O-2"}]}))
>>> [s.behavior for s in shortest_plan(g, "O-1", "O-2")]
['oor', 'cf', 'iol']
>>> named_goal("leave and enter office 2 on the left", g)
'O-2'
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Collection, Mapping, Sequence

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph, Step
from app.maps.schema import NavMap
from app.translator.goals import named_room
from app.translator.metrics import CorpusItem, CorpusScores, score_corpus

__all__ = ["BASELINES", "baseline_table", "named_goal", "score_baseline", "shortest_plan"]



def shortest_plan(graph: BehavioralGraph, start: str, goal: str) -> list[Step] | None:
    """The plan of fewest steps, then fewest turns (any step but ``cf``), ties by node id;
    None when the goal cannot be reached (or ``goal`` is a place of several nodes none of
    which is reachable)."""
    best: dict[str, tuple[int, int]] = {start: (0, 0)}
    queue: list[tuple[int, int, str, tuple[Step, ...]]] = [(0, 0, start, ())]
    while queue:
        steps, turns, here, plan = heapq.heappop(queue)
        if graph.place(here) == goal:
            return list(plan)
        if best.get(here, (steps, turns)) < (steps, turns):
            continue
        for edge in graph.out_edges(here):
            cost = (steps + 1, turns + (edge.behavior != "cf"))
            if cost < best.get(edge.target, (1 << 30, 0)):
                best[edge.target] = cost
                heapq.heappush(queue, (*cost, edge.target,
                                       (*plan, Step(edge.behavior, edge.target))))
    return None


def named_goal(instruction: str, graph: BehavioralGraph) -> str | None:
    """The last place the instruction names that the map holds
    (:func:`app.translator.goals.named_room`, over the whole instruction)."""
    return named_room(instruction, {n.id for n in graph.map.nodes})


def score_baseline(examples: Sequence[Example], maps: Mapping[str, NavMap],
                   goal_of: Callable[[Example, BehavioralGraph], str | None]) -> CorpusScores:
    """Sec. 6.1 scores of "the goal ``goal_of`` gives, then the shortest path"."""
    graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
    rows = []
    for ex in examples:
        graph = graphs[ex.map_id]
        goal = goal_of(ex, graph)
        plan = shortest_plan(graph, ex.start, goal) if goal is not None else None
        end = graph.place(plan[-1].target if plan else ex.start)
        rows.append(CorpusItem(tuple(s.behavior for s in plan or ()), tuple(ex.behaviors),
                               frozenset([end]), graph.place(ex.goal), True))
    return score_corpus(rows)


BASELINES: Mapping[str, Callable[[Example, BehavioralGraph], str | None]] = {
    "named goal + shortest path": lambda ex, g: named_goal(ex.instruction, g),
    "gold goal + shortest path": lambda ex, g: g.place(ex.goal),
}


def baseline_table(train: tuple[Sequence[Example], Mapping[str, NavMap]],
                   dev: tuple[Sequence[Example], Mapping[str, NavMap]],
                   held: Collection[str]) -> list[str]:
    """The Markdown table of every baseline on dev and on the held-out maps ``held`` (every
    train and dev example of them, as Table 3's unseen maps)."""
    sets = {"dev": dev,
            "held-out maps": ([e for e in [*train[0], *dev[0]] if e.map_id in held],
                              {**train[1], **dev[1]})}
    lines = ["| baseline | examples | EM | F1 | ED | GM |",
             "| --- | --- | ---: | ---: | ---: | ---: |"]
    for name, goal_of in BASELINES.items():
        for label, (examples, split_maps) in sets.items():
            s = score_baseline(examples, split_maps, goal_of)
            lines.append(f"| {name} | {label} ({s.n}) | {s.em:.2f} | {s.f1:.2f} | {s.ed:.3f} "
                         f"| {s.gm:.2f} |")
    return lines
