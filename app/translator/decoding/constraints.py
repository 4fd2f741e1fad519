"""The output mask of Eq. (8), vectorised over a batch of maps.

Node sets are boolean tensors ``(B, N)``: on a place-level map the behaviors
decoded so far may have led to several nodes, and the mask allows a behavior
when it is possible from any of them. The stop symbol is always allowed, so no
row is ever fully masked.

>>> from app.maps import NavMap
>>> from app.graph.behavioral import BehavioralGraph
>>> m = NavMap.model_validate({"id": "t", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
...               {"source": "C-1", "behavior": "cf", "target": "C-1"}]})
>>> gt = GraphTensors.from_graphs([BehavioralGraph(m)])
>>> here = gt.start_sets(["O-1"])
>>> [OUTPUT_VOCAB[i] for i in behavior_mask(gt, here)[0].nonzero().flatten().tolist()]
['<stop>', 'oor']
>>> there = gt.advance(here, torch.tensor([OUTPUT_VOCAB.index("oor")]))
>>> [OUTPUT_VOCAB[i] for i in behavior_mask(gt, there)[0].nonzero().flatten().tolist()]
['<stop>', 'cf']
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from app.graph.behavioral import BehavioralGraph
from app.graph.behaviors import BEHAVIOR_INDEX, NEG_INF, OUTPUT_VOCAB, STOP
from app.maps.schema import Edge

__all__ = ["BEHAVIOR_INDEX", "NEG_INF", "OUTPUT_VOCAB", "STOP", "GraphTensors", "behavior_mask",
           "edge_mask"]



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
                    edges: Sequence[Sequence[Edge]] | None = None) -> GraphTensors:
        if edges is None:
            edges = [sorted(g.map.edges, key=lambda e: (e.source, e.behavior, e.target))
                     for g in graphs]
        b = len(graphs)
        e_max = max((len(es) for es in edges), default=0) or 1
        src = torch.zeros(b, e_max, dtype=torch.long)
        dst = torch.zeros(b, e_max, dtype=torch.long)
        beh = torch.full((b, e_max), -1, dtype=torch.long)
        for row, (g, es) in enumerate(zip(graphs, edges, strict=True)):
            if es:
                src[row, : len(es)] = torch.tensor([g.index[e.source] for e in es])
                dst[row, : len(es)] = torch.tensor([g.index[e.target] for e in es])
                beh[row, : len(es)] = torch.tensor([BEHAVIOR_INDEX[e.behavior] for e in es])
        n_max = max(len(g.node_ids) for g in graphs)
        return cls(src, beh, dst, n_max, [g.index for g in graphs], [list(es) for es in edges])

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
        nxt = torch.gather(self.dst, 1, col[:, None]).squeeze(1)
        return torch.where(edge_choice > 0, nxt, current)


def behavior_mask(gt: GraphTensors, node_sets: torch.Tensor) -> torch.Tensor:
    """Allowed outputs ``(B, V)`` over :data:`OUTPUT_VOCAB`, stop always included."""
    active = gt._active(node_sets).float()  # (B, E)
    allowed = torch.zeros(node_sets.shape[0], len(OUTPUT_VOCAB))
    allowed.scatter_add_(1, gt.beh.clamp(min=0), active)  # (B, V)
    mask = allowed > 0
    mask[:, STOP] = True
    return mask


def edge_mask(gt: GraphTensors, current: torch.Tensor) -> torch.Tensor:
    """Allowed choices ``(B, 1 + E)`` for an edge-pointing decoder: stop, then each edge."""
    out = (gt.src == current[:, None]) & (gt.beh >= 0)  # (B, E)
    stop = torch.ones(current.shape[0], 1, dtype=torch.bool)
    return torch.cat([stop, out], dim=1)
