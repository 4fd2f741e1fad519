"""The public Python API of a trained translator.

``Translator.load(dir)`` reads a model folder from ``model_store/`` (or the
``model_store/default`` pointer file); ``translator.plan(map, start,
instruction)`` returns a :class:`PlanResult`; ``plan_batch`` plans many
requests in one forward pass. Errors come from one tree
(:class:`app.translator.errors.TranslatorError`): :class:`UnknownStart`,
:class:`EmptyInstruction`, :class:`ModelStoreError`, ...

Thread-safe: inference runs under ``torch.inference_mode`` on a model in eval
mode; the only shared mutable state is the graph-encoding cache (locked).

``Translator.load(dir, compiled=True)`` runs an edge pointer's decoding stages in
ONNX Runtime, exported from the same torch module at load
(:mod:`app.translator.compiled`); the search, the mask and the plans stay the same
Python. The service plans that way; training and evaluation run eager torch.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from app.graph.behavioral import BehavioralGraph
from app.maps.fingerprints import map_fingerprint
from app.maps.schema import NavMap
from app.translator.batch import Batch
from app.translator.compiled import compile_stages
from app.translator.decoding.decoded import Decoded
from app.translator.decoding.paths import most_likely_path
from app.translator.errors import (
    EmptyInstruction,
    ModelStoreError,
    TranslatorError,
    TranslatorInputError,
    UnknownStart,
)
from app.translator.featurizer import _LRU, Featurizer, graph_cache
from app.translator.goals import honour_named_goals
from app.translator.landmark_goals import LandmarkGoals, prefer_landmark_goals
from app.translator.models.edge_pointer import DecodingStages, EdgePointerModel, plan_edges
from app.translator.models.ensemble import EnsembleModel
from app.translator.plans import (
    PlanJob,
    PlanResult,
    check_requests,
    reads_driven_routes,
    route_warnings,
)
from app.translator.store.folder import StoredModel, load_model

__all__ = ["EmptyInstruction", "ModelStoreError", "PlanJob", "PlanResult", "Translator",
           "TranslatorError", "TranslatorInputError", "UnknownStart"]


def _node_path(graph: BehavioralGraph, start: str, d: Decoded, triplets: list[tuple[str, str, str]]
               ) -> tuple[list[str], list[str]]:
    """The node path to report and the warnings it needs."""
    if d.path is not None:
        return d.path, []
    sets = graph.reachable_sets(start, d.behaviors)
    runnable = next((i for i, s in enumerate(sets) if not s), len(sets)) - 1
    behaviors = d.behaviors[:runnable]
    attention = d.attention if d.attends_to == "triplets" else []
    path = most_likely_path(graph, start, behaviors, attention, triplets) or [start]
    warnings = []
    if runnable < len(d.behaviors):
        here = ", ".join(sorted(sets[runnable]))
        warnings.append(f"the plan cannot run on map {graph.id!r}: step {runnable + 1} "
                        f"({d.behaviors[runnable]!r}) is not possible from {here}; the path "
                        "stops before it")
    if len(graph.paths(start, behaviors, limit=2)) > 1:
        how = ("the one whose edges the decoder attended to most" if len(attention)
               else "the first in alphabetical order")
        warnings.append("the behaviors fit several node paths on this place-level map; "
                        f"the path shown is {how}")
    return path, warnings


# What the compiled stages are traced on: any inference batch of two rows will do.
_EXPORT_MAP = NavMap.model_validate({
    "id": "export", "nodes": [{"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"},
                              {"id": "R-1", "type": "room"}],
    "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
              {"source": "C-1", "behavior": "cf", "target": "C-1"},
              {"source": "C-1", "behavior": "iol", "target": "R-1"},
              {"source": "R-1", "behavior": "oor", "target": "C-1"}]})
EXPORT_REQUESTS = [(_EXPORT_MAP, "O-1", "go out and turn right then enter the room on the left"),
                   (_EXPORT_MAP, "R-1", "leave the room")]


def _stacked(rows: Sequence[torch.Tensor], length: int) -> torch.Tensor:
    """Cached graph encodings of rows, triplets on their next-to-last axis (``(P, l, H)``
    an edge pointer's, ``(l, D)`` a behavior decoder's), as one batch padded with zeros to
    ``length`` triplets; a lone full-length row is a view, not a copy."""
    first = rows[0]
    if len(rows) == 1 and first.shape[-2] == length:
        return first[None]
    out = first.new_zeros((len(rows), *first.shape[:-2], length, first.shape[-1]))
    for row, h in enumerate(rows):
        out[row, ..., : h.shape[-2], :] = h
    return out


STEP_BYTES = 5 << 18  # 1.25 MiB: the most a decoding step's (rows, edges, hidden) tensors
# may weigh. Past it the step's attention over the edges costs more a row: plan_batch of 96
# requests on fine map20 (314 edges) gave 204 plans/s searched 8 rows at a time, 152 at 32
# (benchmarks/batch_rows.py). An ensemble's members step one after another, each within it.


def rows_at_once(edges: int, hidden: int, beam: int) -> int:
    """How many requests one search takes at once, so that a step's tensors of
    ``rows * beam`` rows over ``edges`` edges stay within :data:`STEP_BYTES`.

    >>> rows_at_once(314, 128, 1), rows_at_once(314, 128, 4), rows_at_once(132, 128, 1)
    (8, 2, 19)
    >>> rows_at_once(5000, 128, 16)
    1
    """
    return max(1, STEP_BYTES // (4 * max(edges, 1) * hidden * beam))


def _new_graph_cache() -> _LRU:
    """Keyed by (map contents, start, ...); a hit is one row's encoding tensor."""
    return graph_cache(lambda t: t.element_size() * t.nelement())


class Translator:
    """A loaded model, ready to plan. Thread-safe for concurrent ``plan`` calls."""

    name: str
    version: str

    def __init__(self, model: torch.nn.Module, featurizer: Featurizer, stored: StoredModel,
                 *, compiled: bool = False, named_goals: bool = True,
                 landmark_goals: bool = True):
        self.model = model.eval()
        self.named_goals = named_goals  # hold plans to the room the words name (goals.py)
        # prefer the goals the landmark words ended at in training or in the map's own
        # described routes, or the rooms by the landmarks the map marks (landmark_goals.py);
        # a folder without a table reads the maps alone
        self.landmark_goals = (stored.landmark_goals or LandmarkGoals({})
                               ) if landmark_goals else None
        self.featurizer = featurizer
        self.stored = stored
        self.name = stored.name
        self.version = stored.version
        self.config: dict[str, Any] = stored.config
        self._graph_cache = _new_graph_cache()
        self._cacheable = hasattr(model, "encode_graph") and stored.model_config.use_graph
        self.reads_routes = reads_driven_routes(stored.model_config)
        self.edge_model: EdgePointerModel | EnsembleModel | None = (
            model if isinstance(model, EdgePointerModel | EnsembleModel) else None)
        self.stages: DecodingStages | None = self.edge_model
        if compiled:
            if self.edge_model is None:
                raise ModelStoreError(f"model {stored.name!r} has a {stored.model_config.decoder!r}"
                                      " decoder; only edge pointers run compiled")
            self.stages = compile_stages(self.edge_model, featurizer.batch(EXPORT_REQUESTS))
        self.engine = "onnx" if compiled else "torch"

    @classmethod
    def load(cls, directory: str | Path, *, compiled: bool = False, named_goals: bool = True,
             landmark_goals: bool = True) -> Translator:
        """Verify and load a model folder; ``compiled`` runs an edge pointer in ONNX
        Runtime (:mod:`app.translator.compiled`); ``named_goals`` ends a plan in the room
        the instruction's last sentence names where a small beam allows
        (:mod:`app.translator.goals`); ``landmark_goals`` uses the folder's landmark goals
        where it has them, the maps' described routes and the landmarks they mark
        (:mod:`app.translator.landmark_goals`)."""
        model, featurizer, stored = load_model(directory)
        return cls(model, featurizer, stored, compiled=compiled, named_goals=named_goals,
                   landmark_goals=landmark_goals)

    def clear_cache(self) -> None:
        """Forget every cached graph encoding (keys are map contents, so edits never hit)."""
        self._graph_cache = _new_graph_cache()

    def plan(self, navmap: NavMap, start: str, instruction: str, *, beam_size: int = 1
             ) -> PlanResult:
        return self.plan_batch([PlanJob(navmap, start, instruction, beam_size)])[0]

    def plan_batch(self, requests: Sequence[PlanJob]) -> list[PlanResult]:
        """Plan every request; requests with the same beam size share one forward pass.
        With ``named_goals``, a plan that misses the room its instruction names is
        searched again (:func:`app.translator.goals.honour_named_goals`); with landmark
        goals, one whose last sentence names no room but a landmark is searched again and
        may end where that word's instructions ended, in training or in the map's described
        routes, or by the landmarks the map marks
        (:func:`app.translator.landmark_goals.prefer_landmark_goals`)."""
        check_requests(requests)
        results = self._searched(requests)
        if self.named_goals:
            results = honour_named_goals(requests, results, self._searched)
        if self.landmark_goals is not None:
            results = prefer_landmark_goals(requests, results, self._searched,
                                            self.landmark_goals, self.featurizer.graph)
        return results

    def _searched(self, requests: Sequence[PlanJob]) -> list[PlanResult]:
        out: list[PlanResult | None] = [None] * len(requests)
        for beam in sorted({r.beam_size for r in requests}):
            same = [i for i, r in enumerate(requests) if r.beam_size == beam]
            n = self._rows_at_once([requests[i] for i in same], beam)
            for idx in (same[k:k + n] for k in range(0, len(same), n)):
                batch = self.featurizer.batch([(requests[i].map, requests[i].start,
                                                requests[i].instruction) for i in idx])
                with torch.inference_mode():
                    decoded = self._decode(batch, beam)
                for row, (i, d) in enumerate(zip(idx, decoded, strict=True)):
                    out[i] = self._result(batch, row, d)
        return [r for r in out if r is not None]

    def _rows_at_once(self, requests: Sequence[PlanJob], beam: int) -> int:
        """An edge pointer searches a large batch in parts (:func:`rows_at_once`); other
        decoders take it whole."""
        if self.edge_model is None:
            return max(len(requests), 1)
        edges = min(max(len(r.map.edges) for r in requests), self.featurizer.max_triplets)
        return rows_at_once(edges, self.edge_model.config.hidden, beam)

    def _decode(self, batch: Batch, beam: int) -> list[Decoded]:
        model: Any = self.model
        if not self._cacheable:
            decoded: list[Decoded] = model.decode(batch, beam_size=beam)
            return decoded
        edge, stages = self.edge_model, self.stages
        fz = self.featurizer
        keys = [(map_fingerprint(g.map), s, fz.ordered, fz.max_triplets)
                for g, s in zip(batch.graphs, batch.starts, strict=True)]
        hits = [self._graph_cache.get(k) for k in keys]
        if any(h is None for h in hits):
            fresh = (model.encode_graph(batch) if edge is None or stages is None  # (B, ..., L, D)
                     else stages.edge_states(*edge.edge_inputs(batch, edge.keep_memory(batch))))
            for row, k in enumerate(keys):
                if hits[row] is None:
                    hits[row] = fresh[row, ..., : int(batch.triplet_lengths[row]), :].clone()
                    self._graph_cache.put(k, hits[row])
        enc = _stacked(hits, batch.triplets.shape[1])
        if edge is None or stages is None:
            decoded = model.decode(batch, beam_size=beam, graph_encoding=enc)
            return decoded
        return plan_edges(edge, stages, batch, beam_size=beam, graph_encoding=enc)

    def _result(self, batch: Batch, row: int, d: Decoded, *, top: bool = True) -> PlanResult:
        graph, start, enc = batch.graphs[row], batch.starts[row], batch.encodings[row]
        path, warnings = _node_path(graph, start, d, enc.steps)
        if top:
            warnings = [*batch.warnings[row], *warnings,
                        *route_warnings(graph.map, self.reads_routes)]
        attention = d.attention if d.attends_to == "triplets" else []
        if top and d.attends_to != "triplets":
            warnings.append("this model attends to the instruction's words, not to the map; "
                            "attention over triplets is empty")
        alternatives = ([self._result(batch, row, a, top=False) for a in d.alternatives]
                        if top else [])
        return PlanResult(behaviors=list(d.behaviors), path=path, goal=path[-1],
                          score=float(d.score), triplets=list(enc.texts),
                          attention=attention, alternatives=alternatives, warnings=warnings,
                          decode_steps=len(d.attention), choices=d.choices,
                          model=f"{self.name}@{self.version}")
