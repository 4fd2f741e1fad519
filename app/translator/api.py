"""The public Python API of a trained translator.

``Translator.load(dir)`` reads a model folder from ``model_store/``;
``translator.plan(map, start, instruction)`` returns a :class:`PlanResult`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from app.maps.schema import NavMap

__all__ = ["PlanRequest", "PlanResult", "Translator"]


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


class Translator:
    """A loaded model, ready to plan. Thread-safe for concurrent ``plan`` calls."""

    name: str
    version: str

    @classmethod
    def load(cls, directory: str | Path) -> Translator:
        raise NotImplementedError("Translator.load: see issue 3 (translator)")

    def plan(self, navmap: NavMap, start: str, instruction: str, *, beam_size: int = 1
             ) -> PlanResult:
        raise NotImplementedError("Translator.plan: see issue 3 (translator)")

    def plan_batch(self, requests: Sequence[PlanRequest]) -> list[PlanResult]:
        raise NotImplementedError("Translator.plan_batch: see issue 3 (translator)")
