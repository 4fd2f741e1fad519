"""One featurized example or request, before batching (torch-free)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph
from app.graph.triplets import TripletEncoding

__all__ = ["Item"]


@dataclass(frozen=True)
class Item:
    """One featurized example or request, before batching."""

    word_ids: list[int]
    encoding: TripletEncoding
    triplet_ids: np.ndarray  # (L, 3) int64 graph-token ids, one row per triplet
    edge_index: np.ndarray  # (3, L) int64: GraphTensors' src, beh and dst of the triplets
    graph: BehavioralGraph
    start: str
    start_id: int  # the start node's graph-token id
    words: list[str]  # the preprocessed tokens (for attention pictures)
    warnings: tuple[str, ...] = ()
    example: Example | None = None
