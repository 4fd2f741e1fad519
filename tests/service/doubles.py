"""Test doubles for the translator. Nothing here is a model: it is for service tests only.

``FirstValidPlannerDouble`` walks the map by taking, at each step, the first
outgoing edge (by behavior, then target) that it has not taken yet. It keeps
the :class:`app.translator.api.Translator` contract (plan, plan_batch, name,
version, warnings for truncation) so that the HTTP layer can be tested
deterministically and fast.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from pathlib import Path

from app.graph.behavioral import BehavioralGraph
from app.graph.triplets import encode_triplets
from app.maps.schema import NavMap
from app.translator.api import PlanJob, PlanResult

MAX_WORDS = 150


class FirstValidPlannerDouble:
    """Deterministic stand-in for a translator (a test double, not a model)."""

    name = "first-valid-test-double"
    version = "0"

    def __init__(self, *, steps: int = 3, max_triplets: int = 300, delay_s: float = 0.0):
        self.steps = steps
        self.max_triplets = max_triplets
        self.delay_s = delay_s
        self.calls = 0
        self.batch_sizes: list[int] = []
        self._lock = threading.Lock()

    def _walk(self, graph: BehavioralGraph, start: str, steps: int) -> tuple[list[str], list[str]]:
        behaviors: list[str] = []
        path = [start]
        used: set[tuple[str, str, str]] = set()
        for _ in range(steps):
            fresh = [e for e in graph.out_edges(path[-1])
                     if (e.source, e.behavior, e.target) not in used]
            if not fresh:
                break
            edge = fresh[0]
            used.add((edge.source, edge.behavior, edge.target))
            behaviors.append(edge.behavior)
            path.append(edge.target)
        return behaviors, path

    def plan(self, navmap: NavMap, start: str, instruction: str, *, beam_size: int = 1
             ) -> PlanResult:
        with self._lock:
            self.calls += 1
        if self.delay_s:
            time.sleep(self.delay_s)
        graph = BehavioralGraph(navmap)
        warnings = []
        if len(instruction.split()) > MAX_WORDS:
            warnings.append(f"instruction truncated to its first {MAX_WORDS} words")
        enc = encode_triplets(graph, start, max_triplets=self.max_triplets)
        if enc.truncated:
            warnings.append(f"map truncated to {self.max_triplets} triplets "
                            f"({enc.dropped} dropped)")
        triplets = [str(t) for t in enc.triplets]
        behaviors, path = self._walk(graph, start, self.steps)
        attention = []
        for b, (src, dst) in zip(behaviors, zip(path, path[1:], strict=False), strict=True):
            row = [1.0 if t.source == src and t.edge.behavior == b and t.target == dst else 0.0
                   for t in enc.triplets]
            total = sum(row) or 1.0
            attention.append([w / total for w in row])
        attention.append([1.0 / max(len(triplets), 1)] * len(triplets))  # the stop step
        alternatives = []
        for k in range(1, beam_size):
            alt_b, alt_p = self._walk(graph, start, max(self.steps - k, 0))
            alternatives.append(PlanResult(alt_b, alt_p, alt_p[-1], -0.5 * (k + 1), triplets, []))
        choices = [*attention[:-1], [0.0] * len(triplets)]  # each step sure of its edge
        best = PlanResult(behaviors, path, path[-1], -0.1 * len(behaviors), triplets, attention,
                          warnings=warnings, decode_steps=len(behaviors) + 1, choices=choices)
        if alternatives:
            best.alternatives = [PlanResult(behaviors, path, path[-1], best.score, triplets, []),
                                 *alternatives]
        return best

    def plan_batch(self, requests: Sequence[PlanJob]) -> list[PlanResult]:
        with self._lock:
            self.batch_sizes.append(len(requests))
        return [self.plan(r.map, r.start, r.instruction, beam_size=r.beam_size)
                for r in requests]


def double_factory(double: FirstValidPlannerDouble):
    def factory(directory: Path) -> FirstValidPlannerDouble:
        return double
    return factory
