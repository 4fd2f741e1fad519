"""``LiteTranslator``: the planning API of :class:`app.translator.api.Translator`, without torch.

It loads the same verified model folder and answers with the same
:class:`app.translator.plans.PlanResult`. It runs edge-pointer models only;
:class:`LiteUnsupported` says so for any other, and callers fall back to the
torch translator. Graph encodings are cached per (map contents, start).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from app.data.dataset import Example
from app.lite.edge_pointer import EdgePointerNet, Hypothesis, Moves, beam_search
from app.lite.torchfile import TorchFileError, read_state_dict
from app.maps.schema import NavMap
from app.translator.decoding.runtokens import edge_choices, expand, step_rows
from app.translator.errors import ModelStoreError, TranslatorError
from app.translator.featurizer import _LRU, graph_cache
from app.translator.item import Item
from app.translator.metrics import CorpusItem, CorpusScores, score_corpus
from app.translator.plans import (
    PlanRequest,
    PlanResult,
    check_requests,
    edge_plan,
    reads_driven_routes,
    route_warnings,
)
from app.translator.store.files import StoredModel, read_model_folder

__all__ = ["LiteTranslator", "LiteUnsupported", "evaluate_examples", "split_members"]

def _new_graph_cache() -> _LRU:
    """Keyed by encoding; a hit is (encoding, arrays of encode_graph, known counts, moves)."""
    return graph_cache(lambda hit: sum(a.nbytes for a in hit[1].values()) + hit[2].nbytes)


def split_members(state: dict[str, Any], members: int) -> list[dict[str, Any]]:
    """An ensemble's one state dict (``members.<i>.<name>``) as one per member."""
    out: list[dict[str, Any]] = [{} for _ in range(members)]
    for key, value in state.items():
        head, _, rest = key.partition(".")
        index, _, name = rest.partition(".")
        if head != "members" or not index.isdigit() or not name:
            raise KeyError(f"{key} (an ensemble's weights are named members.<i>.<name>)")
        if int(index) >= members:
            raise ValueError(f"{key} belongs to member {index}, and config.json names "
                             f"{members} members")
        out[int(index)][name] = value
    return out


class LiteUnsupported(TranslatorError):
    """The model is not one the NumPy engine runs (it runs edge pointers only)."""


class LiteTranslator:
    """A stored edge-pointer model, planning in NumPy. Its caches take locks, but two
    threads may encode the same (map, start) twice; the service hands it only requests
    that find the planner idle, one at a time, and batches the rest with torch."""

    name: str
    version: str

    def __init__(self, net: EdgePointerNet, stored: StoredModel):
        self.net = net
        self.featurizer = net.featurizer
        self.stored = stored
        self.name, self.version = stored.name, stored.version
        self._cache = _new_graph_cache()
        self.reads_routes = reads_driven_routes(stored.model_config)

    @classmethod
    def load(cls, directory: str | Path) -> LiteTranslator:
        folder = read_model_folder(directory)
        mc = folder.stored.model_config
        if mc.decoder != "edge" or not mc.use_graph:
            raise LiteUnsupported(f"model {folder.stored.name!r} has a {mc.decoder!r} decoder; "
                                  "the NumPy engine runs edge-pointer models only")
        try:
            state = read_state_dict(folder.weights)
            members = folder.stored.members
            net = EdgePointerNet(split_members(state, members) if members > 1 else [state],
                                 mc, folder.featurizer)
        except TorchFileError as err:
            raise ModelStoreError(f"{folder.stored.directory / 'weights.pt'}: {err}") from err
        except KeyError as err:
            raise ModelStoreError(f"{folder.stored.directory / 'weights.pt'} lacks the weights "
                                  f"{err.args[0]} that config.json needs") from err
        except ValueError as err:
            raise ModelStoreError(f"{folder.stored.directory / 'weights.pt'} does not match "
                                  f"config.json and vocab.json: {err}") from err
        return cls(net, folder.stored)

    def clear_cache(self) -> None:
        """Forget every cached graph encoding."""
        self._cache = _new_graph_cache()

    def plan_batch(self, requests: Sequence[PlanRequest]) -> list[PlanResult]:
        """Plan every request, one after the other (this engine does not batch)."""
        check_requests(requests)
        return [self._plan(r.map, r.start, r.instruction, r.beam_size) for r in requests]

    def plan(self, navmap: NavMap, start: str, instruction: str, *, beam_size: int = 1
             ) -> PlanResult:
        return self.plan_batch([PlanRequest(navmap, start, instruction, beam_size)])[0]

    def _plan(self, navmap: NavMap, start: str, instruction: str, beam_size: int
              ) -> PlanResult:
        fz = self.featurizer
        item = fz.item(fz.graph(navmap), start, instruction)
        warnings = [*item.warnings, *route_warnings(navmap, self.reads_routes)]
        if not item.encoding.triplets:  # nothing to point at: the one step is stop
            return PlanResult(behaviors=[], path=[start], goal=start, score=0.0, triplets=[],
                              attention=[[]], choices=[[]], decode_steps=1,
                              warnings=warnings)
        graph, known, moves = self._graph_parts(item)
        state = self.net.start(item.word_ids, graph, known)
        hyps = beam_search(self.net, state, item.graph, item.encoding, start,
                           beam_size=beam_size, max_steps=self.net.config.max_decode_steps,
                           moves=moves)
        results = [self._result(item, h) for h in hyps] or [self._result(item, None)]
        best = results[0]
        best.alternatives = results[1:]
        best.warnings = warnings
        return best

    def _graph_parts(self, item: Item) -> tuple[Any, Any, Moves]:
        """Edge encodings (with their projections), known route counts and allowed moves
        of the item's map and start."""
        # The featurizer caches one encoding per (map contents, start): key by it.
        enc = item.encoding
        hit = self._cache.get(id(enc))
        if hit is None or hit[0] is not enc:
            hit = (enc, self.net.encode_graph(item.graph, enc, item.start),
                   self.net.known(item.graph, enc, item.start),
                   Moves.of(item.graph, enc, self.net.runs))
            self._cache.put(id(enc), hit)
        return hit[1], hit[2], hit[3]

    def _result(self, item: Item, hyp: Hypothesis | None) -> PlanResult:
        triplets = item.encoding.triplets
        tokens = hyp.tokens if hyp is not None else []
        runs = self.net.runs
        idx = (expand(tokens, item.encoding, item.start) if runs
               else [t - 1 for t in tokens if 0 < t <= len(triplets)])
        behaviors, path = edge_plan(item.start, [triplets[i].edge for i in idx])
        if path is None:  # the search follows edges, so a chain always holds
            raise TranslatorError("the decoded edges do not form a path")
        rows = hyp.attention if hyp is not None else []
        logps = hyp.log_probs if hyp is not None else []
        attention = step_rows([np.asarray(row, dtype=float).tolist() for row in rows], tokens,
                              runs=runs)
        choices = step_rows([edge_choices(lp, len(triplets), runs=runs) for lp in logps],
                            tokens, runs=runs)
        return PlanResult(behaviors=behaviors, path=path, goal=path[-1],
                          score=hyp.score if hyp is not None else 0.0,
                          triplets=[" ".join(t.tokens) for t in triplets], attention=attention,
                          decode_steps=len(attention), choices=choices)


def evaluate_examples(lite: LiteTranslator, examples: Sequence[Example],
                      maps: Mapping[str, NavMap], *, beam_size: int = 1) -> CorpusScores:
    """The Sec. 6.1 scores of the engine's plans, one example at a time."""
    rows = []
    for ex in examples:
        r = lite.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam_size)
        rows.append(CorpusItem(tuple(r.behaviors), tuple(ex.behaviors), frozenset([r.goal]),
                               ex.goal, True))  # an edge pointer's plan always runs
    return score_corpus(rows)
