"""Triplet encoding of Sec. 4: the map as a sequence of ⟨p_i; b[attr]; p_j⟩.

>>> from app.maps import NavMap
>>> from app.graph.behavioral import BehavioralGraph
>>> m = NavMap.model_validate({"id": "t", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"},
...     {"id": "B-1", "type": "bathroom"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
...               {"source": "B-1", "behavior": "ool", "target": "C-1"},
...               {"source": "C-1", "behavior": "cf", "target": "C-1",
...                "landmarks": [{"type": "vase", "side": "left"}]}]})
>>> [str(t) for t in encode_triplets(BehavioralGraph(m), "O-1").triplets]
['B-1 ool C-1', 'C-1 cf[vase-l] C-1', 'O-1 oor C-1']
>>> [str(t) for t in encode_triplets(BehavioralGraph(m), "O-1", ordered=True).triplets]
['O-1 oor C-1', 'B-1 ool C-1', 'C-1 cf[vase-l] C-1']
>>> enc = encode_triplets(BehavioralGraph(m), "O-1", max_triplets=1)
>>> [str(t) for t in enc.triplets], enc.dropped
(['O-1 oor C-1'], 2)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from app.graph.behavioral import BehavioralGraph
from app.maps.schema import Edge

__all__ = ["MAX_TRIPLETS", "Triplet", "TripletEncoding", "encode_triplets"]

MAX_TRIPLETS = 300


@dataclass(frozen=True)
class Triplet:
    source: str
    behavior: str  # with attributes, e.g. "cf[2lamp-r]"
    target: str
    edge: Edge

    @property
    def tokens(self) -> tuple[str, str, str]:
        return (self.source, self.behavior, self.target)

    def __str__(self) -> str:
        return " ".join(self.tokens)


@dataclass(frozen=True)
class TripletEncoding:
    triplets: list[Triplet]
    dropped: int  # how many triplets the limit cut off

    @property
    def truncated(self) -> bool:
        return self.dropped > 0

    # Views that every plan on this encoding reads, made once per (cached) encoding.
    @cached_property
    def edges(self) -> list[Edge]:
        return [t.edge for t in self.triplets]

    @cached_property
    def texts(self) -> list[str]:
        """Each triplet as the service shows it: ``"O-1 oor C-1"``."""
        return [str(t) for t in self.triplets]

    @cached_property
    def steps(self) -> list[tuple[str, str, str]]:
        """Each triplet's edge as (source, behavior without attributes, target)."""
        return [(e.source, e.behavior, e.target) for e in self.edges]


def _key(t: Triplet) -> tuple[str, str, str]:
    return t.tokens


def encode_triplets(graph: BehavioralGraph, start: str, *, ordered: bool = False,
                    max_triplets: int = MAX_TRIPLETS) -> TripletEncoding:
    """Triplets in alphabetical order, or with those around ``start`` first.

    Truncation to ``max_triplets`` keeps every triplet that touches ``start``
    (its own exits first), then fills up in output order.
    """
    graph.require(start)
    all_triplets = sorted(
        (Triplet(e.source, e.attr_token(), e.target, e) for e in graph.map.edges), key=_key)
    own = [t for t in all_triplets if t.source == start]
    into = [t for t in all_triplets if t.target == start and t.source != start]
    rest = [t for t in all_triplets if t.source != start and t.target != start]
    around = own + into
    if ordered:
        chosen = (around + rest)[: max(max_triplets, len(own))]
    else:
        keep = around[: max(max_triplets, len(own))]
        chosen = sorted(keep + rest[: max(0, max_triplets - len(keep))], key=_key)
    return TripletEncoding(chosen, len(all_triplets) - len(chosen))
