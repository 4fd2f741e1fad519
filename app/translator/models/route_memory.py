"""The edge pointer's route memory as the model holds it: three buffers and their caches.

The counts themselves are :class:`app.translator.models.routes.RouteTable`; the
model keeps them as buffers beside its weights (``route_keys``, ``route_counts``,
``route_support``), and this object reads them back as a table, caches the known
counts of each (map, start), and lays them out per batch for the decoder.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch import nn

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph
from app.maps.fingerprints import routes_fingerprint
from app.maps.schema import NavMap
from app.translator.batch import Batch
from app.translator.featurizer import _LRU
from app.translator.models.mapkeys import map_key
from app.translator.models.routes import ROUTE_CAPACITY, KnownCounts, RouteTable

__all__ = ["BUFFERS", "KNOWN_CACHE", "RouteMemory"]

KNOWN_CACHE = 4096  # (map, start) pairs whose known route counts stay cached
BUFFERS = ("route_keys", "route_counts", "route_support")


class RouteMemory:
    """The route buffers of ``model`` (registered on it, so they load with its weights)."""

    def __init__(self, model: nn.Module):
        self.model = model
        for name, value in zip(BUFFERS, RouteTable().to_arrays(), strict=True):
            model.register_buffer(name, torch.from_numpy(value))
        self._table: RouteTable | None = None
        self._cache = _LRU(KNOWN_CACHE)  # (map key, start, routes) -> KnownCounts
        model.register_load_state_dict_post_hook(lambda *_: self.forget())

    def learn(self, examples: Sequence[Example], maps: Mapping[str, NavMap]) -> int:
        """Fill the buffers from the training examples; returns how many keys they hold."""
        graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
        table = RouteTable.build(examples, graphs, {k: map_key(g) for k, g in graphs.items()})
        for name, value in zip(BUFFERS, table.to_arrays(ROUTE_CAPACITY), strict=True):
            getattr(self.model, name).copy_(torch.from_numpy(value))
        self.forget()
        self._table = table
        return len(table)

    def forget(self) -> None:
        """Drop what was derived from the buffers (they were just replaced)."""
        self._table = None
        self._cache = _LRU(KNOWN_CACHE)

    def table(self) -> RouteTable:
        if self._table is None:
            keys, counts, support = (getattr(self.model, n).numpy() for n in BUFFERS)
            self._table = RouteTable.from_arrays(keys, counts, support)
        return self._table

    def known(self, batch: Batch, keep: torch.Tensor | None, *, off: bool = False,
              leave_out_own: bool = False) -> torch.Tensor:
        """``(B, L + 1, L)``: known cf counts between entry and exit edges (0 unknown).

        ``keep`` says which rows read the memory; ``None`` means every row, unless
        ``off``. ``leave_out_own`` (training) leaves out what only the row's own
        example taught the memory.
        """
        table = self.table()
        length = batch.gt.src.shape[1]
        out = torch.zeros(batch.size, length + 1, length, dtype=torch.long)
        if keep is None and off:
            return out
        for row in range(batch.size):
            if keep is not None and not keep[row]:
                continue
            graph, start, enc = batch.graphs[row], batch.starts[row], batch.encodings[row]
            key = map_key(graph)
            cache_key = (key, start, routes_fingerprint(graph.map))
            cached: KnownCounts | None = self._cache.get(cache_key)
            if cached is None:
                cached = table.known(graph, enc, start, key)
                self._cache.put(cache_key, cached)
            own = (table.own_keys(batch.gold[row], graph, key)
                   if leave_out_own and batch.gold is not None else frozenset())
            rows, cols, values = cached.cells(own)
            if rows:
                out[row, rows, cols] = torch.tensor(values, dtype=torch.long)
        return out
