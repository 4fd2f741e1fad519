"""The decoder's attention: over the instruction's words, and over the map's edges.

Both score keys projected beforehand (the words' once per instruction, the edges' once
per map and start, :meth:`EdgePointerModel.edge_states`) against the decoder's state
and return the context and the weights. :class:`WordAttention` is Bahdanau's additive
form, a ``tanh`` over every key at each step; :class:`DotAttention` a scaled dot
product, which the edge decoder can take instead (``ModelConfig.edge_attention``): on
a fine map of 314 edges the additive form is most of a step's arithmetic
(``benchmarks/attention_cost.py``).

>>> import torch
>>> h, keys, mask = torch.zeros(2, 4), torch.zeros(2, 3, 4), torch.ones(2, 3, dtype=torch.bool)
>>> [tuple(t.shape) for t in DotAttention(4, 4)(h, keys, torch.ones(2, 3, 5), mask)]
[(2, 5), (2, 3)]
"""

from __future__ import annotations

import torch
from torch import nn

from app.translator.decoding.constraints import NEG_INF

__all__ = ["EDGE_ATTENTION", "Attention", "DotAttention", "WordAttention", "weighted"]


def weighted(scores: torch.Tensor, values: torch.Tensor, mask: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """The context ``(R, D)`` of ``values (R, M, D)`` under the softmax of ``scores (R, M)``
    over the keys ``mask`` keeps, and those weights ``(R, M)``."""
    a = torch.softmax(scores.masked_fill(~mask, NEG_INF), dim=-1)  # (R, M)
    return torch.bmm(a[:, None], values).squeeze(1), a


class WordAttention(nn.Module):
    """Additive attention of the decoder state over the encoded instruction (and, in the
    models trained so far, over the edges)."""

    def __init__(self, hidden: int, memory: int):
        super().__init__()
        self.query = nn.Linear(hidden, hidden, bias=False)
        self.key = nn.Linear(memory, hidden)
        self.v = nn.Linear(hidden, 1, bias=False)

    def forward(self, h: torch.Tensor, keys: torch.Tensor, values: torch.Tensor,
                mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        e = self.v(torch.tanh(self.query(h)[:, None] + keys)).squeeze(-1)  # (R, M)
        return weighted(e, values, mask)


class DotAttention(nn.Module):
    """Scaled dot-product attention of the decoder state over keys projected beforehand
    (the edges' keys, once per map and start): no tanh over every edge at each step."""

    def __init__(self, hidden: int, memory: int):
        super().__init__()
        self.query = nn.Linear(hidden, hidden, bias=False)
        self.key = nn.Linear(memory, hidden)
        self.scale = float(hidden) ** -0.5

    def forward(self, h: torch.Tensor, keys: torch.Tensor, values: torch.Tensor,
                mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        e = torch.bmm(keys, self.query(h)[:, :, None]).squeeze(-1) * self.scale  # (R, M)
        return weighted(e, values, mask)


Attention = WordAttention | DotAttention
EDGE_ATTENTION: dict[str, type[WordAttention] | type[DotAttention]] = {
    "additive": WordAttention, "dot": DotAttention}
