"""The edge pointer's map side: node input ids, and the encoder that gives one vector per edge.

Nodes are encoded from what transfers between maps: their type, the number in
their name (the word "3" for ``O-3``, embedded with the instruction's words) and
whether the robot starts there, plus a map memory slot (:mod:`.mapkeys`) on maps
seen in training. Rounds of message passing along the edges give each node the
context of its neighbourhood; each edge is then its source, behavior and target.

:meth:`EdgeEncoder.forward` reads tensors only, so that it exports as it is
(:mod:`app.translator.compiled`); :class:`NodeFeatures` builds those tensors.
"""

from __future__ import annotations

from typing import cast

import torch
from torch import nn

from app.graph.behavioral import BehavioralGraph
from app.graph.behaviors import N_BEHAVIORS
from app.maps.schema import NODE_TYPES
from app.translator.batch import Batch
from app.translator.config import ModelConfig
from app.translator.featurizer import Featurizer
from app.translator.models.mapkeys import MEMORY_BUCKETS, map_key, memory_slot

__all__ = ["ROUNDS", "EdgeEncoder", "EdgeIndex", "NodeFeatures"]

TYPE_INDEX = {t: i for i, t in enumerate(NODE_TYPES)}
ROUNDS = 2  # rounds of message passing
GRAPH_IDS_CACHE = 1024  # maps whose node ids stay cached


class NodeFeatures:
    """Per-node input ids of a batch: type, name number (as a word), memory slot, start."""

    NAMES = ("type", "number", "memory")

    def __init__(self, featurizer: Featurizer):
        self.featurizer = featurizer
        self._cache: dict[tuple[int, str], tuple[int, list[list[int]]]] = {}

    def _graph_ids(self, graph: BehavioralGraph) -> tuple[int, list[list[int]]]:
        cache_key = (id(graph), graph.id)
        hit = self._cache.get(cache_key)
        if hit is None:
            words = self.featurizer.words
            key = map_key(graph)
            rows = [
                [TYPE_INDEX[graph.nodes[n].type] for n in graph.node_ids],
                [words.encode([n.rsplit("-", 1)[-1]])[0] if "-" in n else 1
                 for n in graph.node_ids],
                [memory_slot(key, n) for n in graph.node_ids],
            ]
            hit = (key, rows)
            if len(self._cache) > GRAPH_IDS_CACHE:
                self._cache.clear()
            self._cache[cache_key] = hit
        return hit

    def key(self, graph: BehavioralGraph) -> int:
        """The map's structure key (:func:`map_key`), cached."""
        return self._graph_ids(graph)[0]

    def keys(self, batch: Batch) -> torch.Tensor:
        """Each row's map structure key ``(B,)``."""
        return torch.tensor([self.key(g) for g in batch.graphs], dtype=torch.long)

    def __call__(self, batch: Batch, keep: torch.Tensor) -> dict[str, torch.Tensor]:
        """The encoder's inputs: long tensors ``(B, N)`` type, number, memory (0 where
        ``keep (B,)`` is False), start; and the edges ``src``, ``beh``, ``dst`` ``(B, L)``."""
        b, n = batch.size, batch.gt.num_nodes
        out = {k: torch.zeros(b, n, dtype=torch.long) for k in (*self.NAMES, "start")}
        for row in range(b):
            _, rows = self._graph_ids(batch.graphs[row])
            for name, values in zip(self.NAMES, rows, strict=True):
                out[name][row, : len(values)] = torch.tensor(values)
            out["start"][row, batch.gt.node_index[row][batch.starts[row]]] = 1
        out["memory"] = out["memory"] * keep[:, None]
        gt = batch.gt
        return {**out, "src": gt.src, "beh": gt.beh, "dst": gt.dst}


class EdgeEncoder(nn.Module):
    """Node states from their features, refined by message passing; then one vector per edge."""

    def __init__(self, config: ModelConfig, word_embed: nn.Embedding):
        super().__init__()
        h = self.hidden = config.hidden
        self.word_embed = word_embed
        self.type_embed = nn.Embedding(len(NODE_TYPES), h)
        self.start_embed = nn.Embedding(2, h)
        self.number_proj = nn.Linear(config.word_dim, h)
        self.memory_embed = nn.Embedding(MEMORY_BUCKETS, h, padding_idx=0)
        self.behavior_embed = nn.Embedding(N_BEHAVIORS, h)
        self.messages = nn.ModuleList([nn.Linear(3 * h, h) for _ in range(ROUNDS)])
        self.updates = nn.ModuleList([nn.GRUCell(h, h) for _ in range(ROUNDS)])
        self.edge_proj = nn.Linear(3 * h, h)
        self.dropout = nn.Dropout(config.dropout)

    def forward(self, type: torch.Tensor, number: torch.Tensor, memory: torch.Tensor,
                start: torch.Tensor, src: torch.Tensor, beh: torch.Tensor, dst: torch.Tensor
                ) -> torch.Tensor:
        """Node ids ``(B, N)`` and edges ``(B, L)`` (``beh`` -1 for padding) → ``(B, L, H)``."""
        node = (self.type_embed(type) + self.start_embed(start)
                + self.number_proj(self.word_embed(number))
                + self.memory_embed(memory))  # (B, N, H)
        b, n, h = node.shape[0], node.shape[1], self.hidden  # h constant for the export
        edge_ok = (beh >= 0)[..., None].float()  # (B, L, 1)
        edge = EdgeIndex(beh.clamp(min=0), src[..., None].expand(-1, -1, h),  # (B, L, H)
                      dst[..., None].expand(-1, -1, h), h)
        for message, update in zip(self.messages, self.updates, strict=True):
            msg = torch.relu(edge.linear(cast(nn.Linear, message), node,
                                         self.behavior_embed)) * edge_ok
            incoming = torch.zeros_like(node).scatter_add(1, edge.dst, msg)  # (B, N, H)
            incoming = incoming.scatter_add(1, edge.src, msg)
            node = update(incoming.reshape(b * n, h), node.reshape(b * n, h)).reshape(b, n, h)
        edges = torch.tanh(edge.linear(self.edge_proj, node, self.behavior_embed))
        return self.dropout(edges)  # (B, L, H)


class EdgeIndex:
    """A batch's edges as index tensors: ``beh`` ``(B, L)``, ``src`` and ``dst`` expanded
    to ``(B, L, H)`` for gathering node states."""

    def __init__(self, beh: torch.Tensor, src: torch.Tensor, dst: torch.Tensor, h: int):
        self.beh, self.src, self.dst, self.h = beh, src, dst, h

    def linear(self, layer: nn.Linear, node: torch.Tensor, behaviors: nn.Embedding
               ) -> torch.Tensor:
        """``layer`` applied to each edge's [source state, behavior vector, target state]
        ``(B, L, H)``: its three blocks of columns applied to the node states ``(B, N, H)``
        and to the behavior table before the gather, so that the products are per node
        and per behavior, not per edge (a map has fewer nodes than edges)."""
        w_src, w_beh, w_dst = layer.weight.split(self.h, dim=1)
        behavior = nn.functional.embedding(
            self.beh, nn.functional.linear(behaviors.weight, w_beh, layer.bias))
        return (nn.functional.linear(node, w_src).gather(1, self.src) + behavior
                + nn.functional.linear(node, w_dst).gather(1, self.dst))
