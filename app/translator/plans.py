"""What a translator is asked and what it answers; shared by the torch and NumPy engines."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from app.maps.runs import route_runs
from app.maps.schema import Edge, NavMap
from app.translator.config import ModelConfig
from app.translator.decoding.runtokens import MAX_RUN
from app.translator.errors import EmptyInstruction, TranslatorInputError, UnknownStart

__all__ = ["MAX_BEAM", "PlanJob", "PlanResult", "Rows", "check_requests", "edge_plan",
           "reads_driven_routes", "route_warnings"]

MAX_BEAM = 16
Rows = np.ndarray | list[list[float]]  # one row of floats per decoding step: an array
# ``(steps, triplets)`` from a search, or lists (empty for a model that attends to words)


@dataclass(frozen=True)
class PlanJob:
    map: NavMap
    start: str
    instruction: str
    beam_size: int = 1


def check_requests(requests: Sequence[PlanJob]) -> None:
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


def reads_driven_routes(config: ModelConfig) -> bool:
    """Whether a model reads the cf counts of a map's driven routes (its route memory)."""
    return config.decoder == "edge" and config.route_memory and config.memory_dropout < 1.0


def route_warnings(navmap: NavMap, reads_routes: bool) -> list[str]:
    """The warnings a plan carries when its map has driven routes that the model ignores,
    or counts in them longer than its route memory reads (:data:`MAX_RUN` cf steps)."""
    if not navmap.routes:
        return []
    if not reads_routes:
        return [f"map {navmap.id!r} has {len(navmap.routes)} driven routes, but this model "
                "has no route memory and plans without their cf counts"]
    return [f"routes[{i}] drives {run} cf steps between {entry} and {exit_}, more than the "
            f"{MAX_RUN} the route memory reads; the model plans that count itself"
            for i, entry, exit_, run in route_runs(navmap) if run > MAX_RUN]


@dataclass
class PlanResult:
    behaviors: list[str]
    path: list[str]  # start first; one node per behavior after it
    goal: str
    score: float  # log-probability of the plan under the model
    triplets: list[str]  # the triplets the model saw, in its input order ("O-3 oor C-0")
    attention: Rows  # one row per decoding step over ``triplets``
    alternatives: list[PlanResult] = field(default_factory=list)  # n-best, best first
    warnings: list[str] = field(default_factory=list)  # e.g. truncated instruction or map
    decode_steps: int = 0
    # Edge pointers: per step (rows as in ``attention``), the probability that the step
    # takes each triplet (a cf run's mass on the edge that ends it); empty for the others.
    choices: Rows = field(default_factory=list)
    # The rules that chose this plan over the model's likeliest, in the order they ran:
    # "named_goals" (app/translator/goals.py), "landmark_goals" (landmark_goals.py).
    held: tuple[str, ...] = ()
    # name@version of the model that planned it: of a translator pair, the one of the map's
    # kind (app/translator/pair.py); empty where a caller built the result itself
    model: str = ""


def edge_plan(start: str, edges: Sequence[Edge]) -> tuple[list[str], list[str] | None]:
    """Behaviors and node path of a chain of edges; the path is None if the chain breaks."""
    behaviors: list[str] = [e.behavior for e in edges]
    path = [start]
    for e in edges:
        if e.source != path[-1]:
            return behaviors, None
        path.append(e.target)
    return behaviors, path
