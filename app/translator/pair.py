"""Two translators, one for each kind of map, behind the planning API of one.

A model trained on place-level maps and one trained on fine-grained maps read
different graphs: a corridor is one node in the first, a line of positions in the
second. :class:`TranslatorPair` sends each request to the model of its map's kind
(:attr:`app.maps.schema.NavMap.declares_places`) and answers in the requests' order.

A place-level map drawn to scale (``x`` and ``y`` on every node) says how many
positions lie between its doors, which the place-level model can only guess. With
``layout_twins``, such a map is planned by the fine model on its *layout twin*, the fine
map its layout refines into (:func:`app.refine.orient.refine_layout`), and the plan is
answered in the place-level map's nodes. A request whose start the twin lacks (a
corridor), a map whose layout does not refine, or a plan that does not run on the
place-level map (a twin has ``oio`` between every two facing doors) goes to the
place-level model as before. A twin carries the place-level map's described routes
(those with an instruction), lifted onto its nodes, so the landmark goals read them there.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from app.data.dataset import DatasetError, format_answer, parse_answer
from app.graph.behavioral import BehavioralGraph, PlanError, Step
from app.maps.fingerprints import content_fingerprint
from app.maps.schema import NavMap, Route
from app.maps.validate import MapInvalid
from app.refine.orient import refine_layout
from app.translator.api import Translator
from app.translator.plans import PlanJob, PlanResult

__all__ = ["LAYOUT_NOTE", "TranslatorPair", "described_on", "drawn_to_scale", "layout_twin"]

LAYOUT_NOTE = ("planned on the fine-grained map this map's x/y layout gives: the attention "
               "is over that map's triplets")
TWINS_CACHED = 256  # layout twins kept, by the map's contents


def drawn_to_scale(navmap: NavMap) -> bool:
    """A place-level map with ``x`` and ``y`` on every node (:attr:`NavMap.drawn_to_scale`)."""
    return navmap.drawn_to_scale


def layout_twin(navmap: NavMap) -> NavMap | None:
    """The fine map a place-level map's layout refines into, or None: not drawn to scale,
    or a layout (with the map's driven routes) that does not refine. It carries the map's
    described routes (:func:`described_on`)."""
    if not drawn_to_scale(navmap):
        return None
    try:
        return described_on(refine_layout(navmap).map, navmap)
    except MapInvalid:
        return None


def described_on(fine: NavMap, navmap: NavMap) -> NavMap:
    """``fine`` with the routes of ``navmap`` that carry an instruction, each lifted onto
    ``fine``'s nodes; one that does not run there is left out."""
    described = [r for r in navmap.routes or () if r.instruction is not None]
    if not described:
        return fine
    graph = BehavioralGraph(fine)
    routes = []
    for route in described:
        try:
            start, steps = parse_answer(route.plan)
            lifted = graph.lift(start, steps)
        except (DatasetError, PlanError):
            continue
        routes.append(Route(plan=format_answer(start, lifted), instruction=route.instruction))
    return fine.model_copy(update={"routes": routes or None})


@dataclass(frozen=True)
class _Twin:
    """A place-level map's layout twin, with the graphs of both."""

    map: NavMap
    graph: BehavioralGraph
    place_graph: BehavioralGraph


def _projected(result: PlanResult, twin: BehavioralGraph) -> PlanResult:
    """``result`` of a twin in the place-level map's nodes, alternatives too."""
    return replace(result, path=[twin.place(n) for n in result.path],
                   goal=twin.place(result.goal),
                   alternatives=[_projected(a, twin) for a in result.alternatives],
                   warnings=[*result.warnings, LAYOUT_NOTE])


class TranslatorPair:
    """``place`` plans on place-level maps, ``fine`` on fine-grained ones (and, with
    ``layout_twins``, on the layout twins of place-level maps drawn to scale); ``name``,
    ``version`` and the rest of what describes the service's model are ``place``'s."""

    def __init__(self, place: Translator, fine: Translator, *, layout_twins: bool = False):
        self.place, self.fine = place, fine
        self.name, self.version = place.name, place.version
        self.config: dict[str, Any] = place.config
        self.stored, self.engine = place.stored, place.engine
        self.layout_twins = layout_twins
        self._twins: OrderedDict[str, _Twin | None] = OrderedDict()

    def for_map(self, navmap: NavMap) -> Translator:
        return self.fine if navmap.declares_places else self.place

    def twin(self, navmap: NavMap) -> _Twin | None:
        """The map's layout twin, with the graphs of both maps (cached), or None."""
        if not self.layout_twins or not drawn_to_scale(navmap):  # before hashing the map
            return None
        key = content_fingerprint(navmap)  # hashed once per map object
        if key not in self._twins:
            fine = layout_twin(navmap)
            self._twins[key] = _Twin(fine, BehavioralGraph(fine), BehavioralGraph(navmap)) \
                if fine is not None else None
            while len(self._twins) > TWINS_CACHED:
                self._twins.popitem(last=False)
        self._twins.move_to_end(key)
        return self._twins[key]

    def plan(self, navmap: NavMap, start: str, instruction: str, *, beam_size: int = 1
             ) -> PlanResult:
        return self.plan_batch([PlanJob(navmap, start, instruction, beam_size)])[0]

    def _route(self, job: PlanJob) -> tuple[Translator, PlanJob, _Twin | None]:
        """Which model plans ``job``, on which map; the twin when it is one."""
        twin = self.twin(job.map)
        if twin is not None and job.start in twin.graph:
            return self.fine, replace(job, map=twin.map), twin
        return self.for_map(job.map), job, None

    def plan_batch(self, requests: Sequence[PlanJob]) -> list[PlanResult]:
        """Each model's requests in one call of it, answered in the given order."""
        routed = [self._route(r) for r in requests]
        out: list[PlanResult | None] = [None] * len(requests)
        for model in (self.place, self.fine):
            idx = [i for i, (m, _, _) in enumerate(routed) if m is model]
            if idx:
                for i, result in zip(idx, model.plan_batch([routed[i][1] for i in idx]),
                                     strict=True):
                    out[i] = result
        answers = [r for r in out if r is not None]
        return [self._on_place_map(job, result, twin) if twin is not None else result
                for job, result, (_, _, twin) in zip(requests, answers, routed, strict=True)]

    def _on_place_map(self, job: PlanJob, result: PlanResult, twin: _Twin) -> PlanResult:
        """A twin's plan in ``job``'s place-level nodes; if it does not run there, the
        place-level model's plan instead."""
        projected = _projected(result, twin.graph)
        steps = [Step(b, t) for b, t in zip(projected.behaviors, projected.path[1:], strict=True)]
        try:
            twin.place_graph.execute(job.start, steps)
        except PlanError:
            return self.place.plan(job.map, job.start, job.instruction, beam_size=job.beam_size)
        return projected

    def clear_cache(self) -> None:
        self.place.clear_cache()
        self.fine.clear_cache()
        self._twins.clear()
