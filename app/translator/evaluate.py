"""Decode featurized examples with a model and score them (Sec. 6.1 metrics).

Goal Match follows :func:`app.translator.metrics.goal_match`: the plan must run
and the gold goal must be the only node it can end at. On place-level maps a
behavior-only plan that may end in several places therefore scores 0; every row
of Table 3 is scored the same way.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from app.translator.batch import Item, collate
from app.translator.decoding.decoded import Decoded
from app.translator.metrics import CorpusItem, CorpusScores, score_corpus

__all__ = ["corpus_items", "decode_items", "evaluate_items"]


def decode_items(model: torch.nn.Module, items: Sequence[Item], *, batch_size: int = 512,
                 beam_size: int = 1) -> list[Decoded]:
    """Decode in batches of similar length (faster), returned in the items' order."""
    order = sorted(range(len(items)), key=lambda i: (len(items[i].word_ids),
                                                     len(items[i].triplet_ids)))
    out: list[Decoded | None] = [None] * len(items)
    was_training = model.training
    model.eval()
    try:
        with torch.inference_mode():
            for lo in range(0, len(order), batch_size):
                chunk = order[lo: lo + batch_size]
                decoded = model.decode(collate([items[i] for i in chunk]),  # type: ignore[operator]
                                       beam_size=beam_size)
                for i, d in zip(chunk, decoded, strict=True):
                    out[i] = d
    finally:
        model.train(was_training)
    return [d for d in out if d is not None]


def corpus_items(decoded: Sequence[Decoded], items: Sequence[Item], *,
                 gold_places: bool = False) -> list[CorpusItem]:
    """Predictions beside their gold plans. ``gold_places``: the gold plans are in place
    notation (not lifted onto the items' fine maps), so their goal is a place already."""
    rows = []
    for d, it in zip(decoded, items, strict=True):
        if it.example is None:
            raise ValueError("scoring needs items built from examples with gold plans")
        place = it.graph.place  # GM compares places: on a fine map, through each node's place
        goal = it.example.goal if gold_places else place(it.example.goal)
        rows.append(CorpusItem(tuple(d.behaviors), tuple(it.example.behaviors),
                               frozenset(place(n) for n in d.end_nodes), goal, d.valid))
    return rows


def evaluate_items(model: torch.nn.Module, items: Sequence[Item], *, batch_size: int = 512,
                   beam_size: int = 1) -> tuple[CorpusScores, list[Decoded]]:
    decoded = decode_items(model, items, batch_size=batch_size, beam_size=beam_size)
    return score_corpus(corpus_items(decoded, items)), decoded
