"""What a translator is asked and what it answers; shared by the torch and NumPy engines."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from app.maps.schema import Edge, NavMap

__all__ = ["MAX_BEAM", "PlanRequest", "PlanResult", "edge_plan"]

MAX_BEAM = 16


@dataclass(frozen=True)
class PlanRequest:
    map: NavMap
    start: str
    instruction: str
    beam_size: int = 1


@dataclass
class PlanResult:
    behaviors: list[str]
    path: list[str]  # start first; one node per behavior after it
    goal: str
    score: float  # log-probability of the plan under the model
    triplets: list[str]  # the triplets the model saw, in its input order ("O-3 oor C-0")
    attention: list[list[float]]  # one row per decoding step over ``triplets``
    alternatives: list[PlanResult] = field(default_factory=list)  # n-best, best first
    warnings: list[str] = field(default_factory=list)  # e.g. truncated instruction or map
    decode_steps: int = 0


def edge_plan(start: str, edges: Sequence[Edge]) -> tuple[list[str], list[str] | None]:
    """Behaviors and node path of a chain of edges; the path is None if the chain breaks."""
    behaviors: list[str] = [e.behavior for e in edges]
    path = [start]
    for e in edges:
        if e.source != path[-1]:
            return behaviors, None
        path.append(e.target)
    return behaviors, path
