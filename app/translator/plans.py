"""What a translator is asked and what it answers; shared by the torch and NumPy engines."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from app.maps.schema import Edge, NavMap
from app.translator.errors import EmptyInstruction, TranslatorInputError, UnknownStart

__all__ = ["MAX_BEAM", "PlanRequest", "PlanResult", "check_requests", "edge_plan"]

MAX_BEAM = 16


@dataclass(frozen=True)
class PlanRequest:
    map: NavMap
    start: str
    instruction: str
    beam_size: int = 1


def check_requests(requests: Sequence[PlanRequest]) -> None:
    """Raise the input error of the first bad request, naming it when there are several."""
    for i, r in enumerate(requests):
        which = f"request {i}: " if len(requests) > 1 else ""
        if not isinstance(r.beam_size, int) or not 1 <= r.beam_size <= MAX_BEAM:
            raise TranslatorInputError(f"{which}beam_size must be 1..{MAX_BEAM}, "
                                       f"got {r.beam_size!r}")
        if r.start not in r.map.node_index():
            raise UnknownStart(r.start, r.map.id)
        if not isinstance(r.instruction, str) or not r.instruction.strip():
            raise EmptyInstruction(f"{which}the instruction is empty")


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
