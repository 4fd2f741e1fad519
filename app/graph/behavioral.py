"""The behavioral graph: a map with fast lookups, plan execution on it, and its networkx
``MultiDiGraph`` view (:attr:`BehavioralGraph.nx`, built on first use).

>>> from app.maps import NavMap
>>> m = NavMap.model_validate({"id": "tiny", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"},
...     {"id": "C-2", "type": "corridor"}, {"id": "R-1", "type": "room"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
...               {"source": "C-1", "behavior": "cf", "target": "C-1"},
...               {"source": "C-1", "behavior": "lt", "target": "C-2"},
...               {"source": "C-2", "behavior": "iol", "target": "R-1"}]})
>>> g = BehavioralGraph(m)
>>> sorted(g.valid_behaviors("C-1"))
['cf', 'lt']
>>> g.execute("O-1", [("oor", "C-1"), ("cf", "C-1"), ("lt", "C-2"), ("iol", "R-1")])
['O-1', 'C-1', 'C-1', 'C-2', 'R-1']
>>> g.paths("O-1", ["oor", "lt", "iol"])
[['O-1', 'C-1', 'C-2', 'R-1']]
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import cached_property
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from app.errors import MapError
from app.graph.behaviors import BEHAVIOR_INDEX
from app.maps.schema import Edge, NavMap, Node

if TYPE_CHECKING:
    import networkx as nx

__all__ = ["BehavioralGraph", "PlanError", "Step", "UnknownNode"]

MAX_PATHS = 10_000


class Step(NamedTuple):
    """One plan step: a behavior and the node it reaches."""

    behavior: str
    target: str


class PlanError(MapError):
    """A plan cannot run on the map; ``index`` is the first impossible step."""

    def __init__(self, index: int, reason: str):
        self.index = index
        self.reason = reason
        super().__init__(f"step {index}: {reason}")


class UnknownNode(MapError, KeyError):
    def __init__(self, node: str):
        self.node = node
        super().__init__(f"unknown node {node!r}")

    def __str__(self) -> str:
        return f"unknown node {self.node!r}"


class BehavioralGraph:
    """A validated map with fast lookups of what the robot can do where it is."""

    def __init__(self, navmap: NavMap):
        self.map = navmap
        self.nodes: dict[str, Node] = navmap.node_index()
        self.node_ids: list[str] = sorted(self.nodes)
        self.index: dict[str, int] = {nid: i for i, nid in enumerate(self.node_ids)}
        self._out: dict[str, list[Edge]] = {nid: [] for nid in self.nodes}
        for edge in navmap.edges:
            self._out[edge.source].append(edge)
        for edges in self._out.values():
            edges.sort(key=lambda e: (e.behavior, e.target))
        self._step: dict[tuple[str, str], list[str]] = {}
        for e in navmap.edges:
            self._step.setdefault((e.source, e.behavior), []).append(e.target)

    def edge_index(self, edges: Sequence[Edge]) -> np.ndarray:
        """``(3, E)`` int64: each edge's source index, behavior id in
        :data:`app.graph.behaviors.OUTPUT_VOCAB` and target index."""
        rows = ([self.index[e.source] for e in edges], [BEHAVIOR_INDEX[e.behavior] for e in edges],
                [self.index[e.target] for e in edges])
        return np.array(rows, dtype=np.int64).reshape(3, len(edges))

    @cached_property
    def nx(self) -> nx.MultiDiGraph:
        """The map as a networkx ``MultiDiGraph`` (nodes with type, name and place; edges
        keyed by their index, with their behavior), built on first use: planning never
        needs it, and importing networkx takes a third of a second."""
        import networkx

        graph = networkx.MultiDiGraph()
        for node in self.map.nodes:
            graph.add_node(node.id, type=node.type, name=node.name, place=node.place_id)
        for i, edge in enumerate(self.map.edges):
            graph.add_edge(edge.source, edge.target, key=i, behavior=edge.behavior)
        return graph

    @property
    def id(self) -> str:
        return self.map.id

    @cached_property
    def fine(self) -> bool:
        """Whether this is a fine-grained map: its nodes name the places they lie in."""
        return self.map.declares_places

    def place(self, node: str) -> str:
        """The place ``node`` lies in: itself on a place-level map, else its ``place``."""
        return self.require(node).place_id

    def lift(self, start: str, plan: Iterable[Step | tuple[str, str]]) -> list[Step]:
        """A plan in place notation (behaviors and the places they reach) as this map's
        edges: on a fine-grained map each behavior has one target, which must lie in the
        place the plan names; on a place-level map the plan is its own edges.

        Raises :class:`PlanError` naming the first step that cannot run or ends elsewhere.
        """
        steps = [Step(b, t) for b, t in plan]
        if not self.fine:
            self.execute(start, steps)
            return steps
        if start not in self.nodes:
            raise PlanError(0, f"start node {start!r} is not in map {self.id!r}")
        here = start
        out: list[Step] = []
        for i, (behavior, place) in enumerate(steps):
            reachable = self._step.get((here, behavior))
            if not reachable:
                valid = ", ".join(sorted(self.valid_behaviors(here))) or "none"
                raise PlanError(i, f"'{behavior}' is not possible at {here} (valid: {valid})")
            here = reachable[0]
            if self.place(here) != place:
                raise PlanError(i, f"'{behavior}' from {out[-1].target if out else start} "
                                f"reaches {here} in {self.place(here)}, not {place!r}")
            out.append(Step(behavior, here))
        return out

    def __contains__(self, node: object) -> bool:
        return node in self.nodes

    def require(self, node: str) -> Node:
        try:
            return self.nodes[node]
        except KeyError:
            raise UnknownNode(node) from None

    def out_edges(self, node: str) -> list[Edge]:
        """Outgoing edges of ``node``, sorted by behavior then target."""
        self.require(node)
        return list(self._out[node])

    def valid_behaviors(self, node: str) -> frozenset[str]:
        self.require(node)
        return frozenset(e.behavior for e in self._out[node])

    def successors(self, node: str, behavior: str) -> list[str]:
        """Every node that ``behavior`` can reach from ``node`` (several on place-level maps)."""
        self.require(node)
        return sorted(self._step.get((node, behavior), []))

    def execute(self, start: str, plan: Iterable[Step | tuple[str, str]]) -> list[str]:
        """Run a plan of edges and return the node path, start included."""
        if start not in self.nodes:
            raise PlanError(0, f"start node {start!r} is not in map {self.id!r}")
        path = [start]
        for i, (behavior, target) in enumerate(plan):
            here = path[-1]
            reachable = self._step.get((here, behavior))
            if not reachable:
                valid = ", ".join(sorted(self.valid_behaviors(here))) or "none"
                raise PlanError(i, f"'{behavior}' is not possible at {here} (valid: {valid})")
            if target not in reachable:
                raise PlanError(i, f"'{behavior}' from {here} reaches "
                                f"{', '.join(sorted(reachable))}, not {target!r}")
            path.append(target)
        return path

    def reachable_sets(self, start: str, behaviors: Sequence[str]) -> list[frozenset[str]]:
        """The set of nodes the robot may be at after each prefix of ``behaviors``."""
        self.require(start)
        sets = [frozenset([start])]
        for behavior in behaviors:
            nxt = {t for n in sets[-1] for t in self._step.get((n, behavior), [])}
            sets.append(frozenset(nxt))
        return sets

    def paths(self, start: str, behaviors: Sequence[str], *, limit: int = MAX_PATHS
              ) -> list[list[str]]:
        """Every node path consistent with a behavior-only plan (one on a fine-grained map).

        Returns ``[]`` when the behaviors cannot run; stops after ``limit`` paths.
        """
        sets = self.reachable_sets(start, behaviors)
        if not sets[-1]:
            return []
        # Walk backwards so that only prefixes that can still finish are expanded.
        alive = [set(s) for s in sets]
        for t in range(len(behaviors) - 1, -1, -1):
            alive[t] = {n for n in alive[t]
                        if any(m in alive[t + 1] for m in self._step.get((n, behaviors[t]), []))}
        out: list[list[str]] = []
        stack: list[list[str]] = [[start]]
        while stack and len(out) < limit:
            path = stack.pop()
            t = len(path) - 1
            if t == len(behaviors):
                out.append(path)
                continue
            nexts = sorted(m for m in self._step.get((path[-1], behaviors[t]), [])
                           if m in alive[t + 1])
            stack.extend(path + [m] for m in reversed(nexts))
        return out

    def steps_from_path(self, behaviors: Sequence[str], path: Sequence[str]) -> list[Step]:
        return [Step(b, t) for b, t in zip(behaviors, path[1:], strict=True)]
