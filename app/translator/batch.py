"""Examples → tensors: the :class:`Batch` every translator model reads.

Conventions that models rely on (the pointer decoder included):

- ``words (B, T)`` word ids, 0 = ``<pad>``; ``word_lengths (B,)`` for packed sequences.
- ``triplets (B, L, 3)`` ids in the graph-token vocabulary of the three triplet
  components (source node id, ``behavior[attr]`` token, target node id), 0 = pad.
  An embedding over that vocabulary is the paper's one-hot encoding times a
  learned matrix.
- ``gt`` holds the same edges IN THE SAME ORDER as each row's triplets: edge ``e``
  of row ``b`` is triplet ``e`` of row ``b`` (``batch.encodings[b].triplets[e]``).
- ``target_behaviors (B, S)``: :data:`app.graph.mask.OUTPUT_VOCAB` ids, ending with
  stop, padded with -100. ``target_edges (B, S)``: 1 + index of the gold edge in
  the row's triplets, 0 for stop, -100 for padding (and for an edge the
  truncation dropped). Both are None in inference batches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph
from app.graph.behaviors import BEHAVIOR_INDEX, STOP
from app.graph.triplets import TripletEncoding
from app.maps.schema import Edge
from app.translator.item import Item

__all__ = ["IGNORE", "Batch", "GraphTensors", "Item", "collate"]

IGNORE = -100  # the padding target, ignored by cross-entropy


@dataclass
class GraphTensors:
    """Edge lists of a batch of maps, padded to the longest one.

    ``src``, ``beh`` and ``dst`` are ``(B, E)``; padding edges have ``beh == -1``.
    Edge ``e`` of row ``b`` is ``edges[b][e]``, the order the caller gave.
    """

    src: torch.Tensor
    beh: torch.Tensor
    dst: torch.Tensor
    num_nodes: int
    node_index: list[dict[str, int]]
    edges: list[list[Edge]]

    @classmethod
    def from_graphs(cls, graphs: Sequence[BehavioralGraph],
                    edges: Sequence[Sequence[Edge]] | None = None,
                    index: Sequence[np.ndarray] | None = None) -> GraphTensors:
        """``edges`` default to each map's, sorted; ``index`` is their
        :meth:`BehavioralGraph.edge_index` when the caller has it cached."""
        if edges is None:
            edges = [sorted(g.map.edges, key=lambda e: (e.source, e.behavior, e.target))
                     for g in graphs]
        if index is None:
            index = [g.edge_index(es) for g, es in zip(graphs, edges, strict=True)]
        e_max = max((len(es) for es in edges), default=0) or 1
        rows = torch.zeros(3, len(graphs), e_max, dtype=torch.long)  # src, beh, dst
        rows[1] = -1
        for row, ix in enumerate(index):
            rows[:, row, : ix.shape[1]] = torch.from_numpy(ix)
        n_max = max(len(g.node_ids) for g in graphs)
        return cls(rows[0], rows[1], rows[2], n_max, [g.index for g in graphs],
                   [list(es) for es in edges])

    def start_sets(self, starts: Sequence[str]) -> torch.Tensor:
        """One-node sets ``(B, N)`` for each row's start node."""
        sets = torch.zeros(len(starts), self.num_nodes, dtype=torch.bool)
        for row, s in enumerate(starts):
            sets[row, self.node_index[row][s]] = True
        return sets

    def _active(self, node_sets: torch.Tensor) -> torch.Tensor:
        """Edges leaving any node of each row's set: ``(B, E)``."""
        return torch.gather(node_sets, 1, self.src) & (self.beh >= 0)

    def advance(self, node_sets: torch.Tensor, behaviors: torch.Tensor) -> torch.Tensor:
        """Nodes reachable by taking ``behaviors`` ``(B,)`` from each set; empty if invalid."""
        take = self._active(node_sets) & (self.beh == behaviors[:, None])  # (B, E)
        out = torch.zeros(node_sets.shape, dtype=torch.float32)
        out.scatter_add_(1, self.dst, take.float())  # (B, N)
        return out > 0

    def follow(self, current: torch.Tensor, edge_choice: torch.Tensor) -> torch.Tensor:
        """Target node index ``(B,)`` of the chosen edge column (1-based; 0 is stop)."""
        col = (edge_choice - 1).clamp(min=0)
        nxt = torch.gather(self.dst, 1, col[:, None])[:, 0]
        return torch.where(edge_choice > 0, nxt, current)

    def select(self, index: torch.Tensor) -> GraphTensors:
        """The rows ``index`` (kept or reordered, as beam search needs)."""
        rows = index.tolist()
        return GraphTensors(self.src.index_select(0, index), self.beh.index_select(0, index),
                            self.dst.index_select(0, index), self.num_nodes,
                            [self.node_index[r] for r in rows], [self.edges[r] for r in rows])


@dataclass
class Batch:
    words: torch.Tensor  # (B, T) long
    word_lengths: torch.Tensor  # (B,) long
    triplets: torch.Tensor  # (B, L, 3) long
    triplet_lengths: torch.Tensor  # (B,) long
    start_ids: torch.Tensor  # (B,) long, graph-token id of each start node
    encodings: list[TripletEncoding]
    graphs: list[BehavioralGraph]
    starts: list[str]
    gt: GraphTensors  # edges in triplet order
    target_behaviors: torch.Tensor | None = None  # (B, S) long
    target_edges: torch.Tensor | None = None  # (B, S) long
    gold: list[Example] | None = None
    tokens: list[list[str]] = field(default_factory=list)
    warnings: list[tuple[str, ...]] = field(default_factory=list)

    @property
    def size(self) -> int:
        return int(self.words.shape[0])


def gold_edge_targets(encoding: TripletEncoding, example: Example) -> list[int]:
    """1 + the triplet index of each gold step's edge, then 0 for stop (-100 if dropped)."""
    index: dict[tuple[str, str, str], int] = {}
    for i, edge in enumerate(encoding.steps):
        index.setdefault(edge, i)
    here = example.start
    out = []
    for step in example.plan:
        col = index.get((here, step.behavior, step.target))
        out.append(IGNORE if col is None else col + 1)
        here = step.target
    return [*out, STOP]


def _pad(rows: Sequence[Sequence[int]], fill: int) -> torch.Tensor:
    width = max((len(r) for r in rows), default=0) or 1
    out = torch.full((len(rows), width), fill, dtype=torch.long)
    for i, r in enumerate(rows):
        if r:
            out[i, : len(r)] = torch.tensor(list(r), dtype=torch.long)
    return out


def collate(items: Sequence[Item]) -> Batch:
    """Pad and stack items; targets only when every item carries its gold example."""
    if not items:
        raise ValueError("cannot build a batch from no items")
    words = _pad([it.word_ids for it in items], 0)  # (B, T)
    lengths = torch.tensor([len(it.word_ids) for it in items], dtype=torch.long)
    l_max = max(len(it.triplet_ids) for it in items) or 1
    triplets = torch.zeros(len(items), l_max, 3, dtype=torch.long)  # (B, L, 3)
    for i, it in enumerate(items):
        triplets[i, : len(it.triplet_ids)] = torch.from_numpy(it.triplet_ids)
    t_lengths = torch.tensor([len(it.triplet_ids) for it in items], dtype=torch.long)
    graphs = [it.graph for it in items]
    encodings = [it.encoding for it in items]
    gt = GraphTensors.from_graphs(graphs, edges=[e.edges for e in encodings],
                                  index=[it.edge_index for it in items])
    batch = Batch(words, lengths, triplets, t_lengths,
                  torch.tensor([it.start_id for it in items], dtype=torch.long),
                  encodings, graphs, [it.start for it in items], gt,
                  tokens=[it.words for it in items], warnings=[it.warnings for it in items])
    golds = [it.example for it in items]
    if all(g is not None for g in golds):
        examples = [g for g in golds if g is not None]
        batch.gold = examples
        batch.target_behaviors = _pad(
            [[BEHAVIOR_INDEX[b] for b in ex.behaviors] + [STOP] for ex in examples], IGNORE)
        batch.target_edges = _pad(
            [gold_edge_targets(enc, ex) for enc, ex in zip(encodings, examples, strict=True)],
            IGNORE)
    return batch
