"""Two translators, one for each kind of map, behind the planning API of one.

A model trained on place-level maps and one trained on fine-grained maps read
different graphs: a corridor is one node in the first, a line of positions in the
second. :class:`TranslatorPair` sends each request to the model of its map's kind
(:attr:`app.maps.schema.NavMap.declares_places`) and answers in the requests' order.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from app.maps.schema import NavMap
from app.translator.api import Translator
from app.translator.plans import PlanJob, PlanResult

__all__ = ["TranslatorPair"]


class TranslatorPair:
    """``place`` plans on place-level maps, ``fine`` on fine-grained ones; ``name``,
    ``version`` and the rest of what describes the service's model are ``place``'s."""

    def __init__(self, place: Translator, fine: Translator):
        self.place, self.fine = place, fine
        self.name, self.version = place.name, place.version
        self.config: dict[str, Any] = place.config
        self.stored, self.engine = place.stored, place.engine

    def for_map(self, navmap: NavMap) -> Translator:
        return self.fine if navmap.declares_places else self.place

    def plan(self, navmap: NavMap, start: str, instruction: str, *, beam_size: int = 1
             ) -> PlanResult:
        return self.for_map(navmap).plan(navmap, start, instruction, beam_size=beam_size)

    def plan_batch(self, requests: Sequence[PlanJob]) -> list[PlanResult]:
        """Each kind's requests in one call of its model, answered in the given order."""
        out: list[PlanResult | None] = [None] * len(requests)
        for model in (self.place, self.fine):
            idx = [i for i, r in enumerate(requests) if self.for_map(r.map) is model]
            if idx:
                for i, result in zip(idx, model.plan_batch([requests[i] for i in idx]),
                                     strict=True):
                    out[i] = result
        return [r for r in out if r is not None]

    def clear_cache(self) -> None:
        self.place.clear_cache()
        self.fine.clear_cache()
