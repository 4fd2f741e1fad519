"""One featurized example or request, before batching (torch-free)."""

from __future__ import annotations

from dataclasses import dataclass

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph
from app.graph.triplets import TripletEncoding

__all__ = ["Item"]


@dataclass(frozen=True)
class Item:
    """One featurized example or request, before batching."""

    word_ids: list[int]
    encoding: TripletEncoding
    triplet_ids: list[tuple[int, int, int]]
    graph: BehavioralGraph
    start: str
    start_id: int  # the start node's graph-token id
    words: list[str]  # the preprocessed tokens (for attention pictures)
    warnings: tuple[str, ...] = ()
    example: Example | None = None
