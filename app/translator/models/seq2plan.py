"""The paper's model (Sec. 4), bottom-up: encoders, attention, FC, decoder, whole model.

- Embed layer: 100-d word vectors (GloVe when given, else learned). Triplet
  components are ids in one graph-token vocabulary (node ids and
  ``behavior[attr]`` tokens); an ``nn.Embedding`` over it is exactly a one-hot
  vector times a learned matrix. A triplet is its three component vectors
  concatenated.
- Encoder layer: two BiGRUs (H = 128), length-aware (:class:`BiGRU`: the same
  outputs as packed sequences). Rows of a batch that share the same triplet
  sequence (the same map, and start when ordered) are encoded once.
- Attention layer (Eqs. 2-3): each encoded triplet attends over the words,
  ``e_ij = G_i W I_j``; ``F_i = [R_i; G_i]``.
- FC layer: ``4H → H`` (with a ReLU), giving the context ``C``.
- Decoder (Eqs. 5-7): a GRU cell fed the one-hot previous behavior (a "go"
  symbol first), additive attention over ``C``, logits ``W3 [S_t; h_t]``. Its
  first state is ``tanh(W [last instruction states; start node vector])``: the
  START input of the paper's Figure 1.
- Output layer (Eq. 8): :class:`BehaviorConstraint` adds ``NEG_INF`` to the
  behaviors impossible from every node the plan so far may have reached. The
  mask is applied in training too (following the gold prefix) and in decoding.
- Ablation (``use_graph=False``): no graph input, no attention and FC layers; the
  decoder attends over the instruction encoding.

Dropout (0.5) follows both encoders and the FC layer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from torch import nn

from app.translator.batch import IGNORE, Batch
from app.translator.config import ModelConfig
from app.translator.decoding.constraints import (
    NEG_INF,
    OUTPUT_VOCAB,
    BehaviorConstraint,
    Constraint,
    NoConstraint,
    apply_mask,
)
from app.translator.decoding.decoded import Decoded
from app.translator.decoding.paths import behavior_decoded
from app.translator.decoding.search import State, make_search
from app.translator.errors import ModelBuildError

if TYPE_CHECKING:
    from app.translator.featurizer import Featurizer

__all__ = ["GO", "BiGRU", "Decoder", "Dropout", "GraphEncoder", "GraphToInstructionAttention",
           "InstructionEncoder", "Seq2Plan"]

V = len(OUTPUT_VOCAB)
GO = V  # the decoder's first input; the one-hot input has V + 1 entries


class Dropout(nn.Module):
    """Inverted dropout with a mask drawn from random bytes (rate rounded to 1/256).

    Drawing bytes is about three times faster on CPU than ``nn.Dropout``'s
    Bernoulli draw, which took a tenth of a training step; for the paper's 0.5
    the rate is exact. Draws from the default generator, like ``nn.Dropout``.
    """

    def __init__(self, p: float):
        super().__init__()
        self.cut = round(p * 256)
        self.scale = 256 / (256 - self.cut) if self.cut < 256 else 0.0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.cut == 0:
            return x
        keep = torch.randint(0, 256, x.shape, dtype=torch.uint8) >= self.cut
        return x * keep * self.scale


class BiGRU(nn.Module):
    """A bidirectional GRU over padded sequences that gives what packing gives.

    The forward GRU runs over the padded rows (padding comes after the words,
    so it never reaches a real position); the backward GRU runs over each row
    reversed within its own length. At every real position the outputs equal
    those of ``nn.GRU(bidirectional=True)`` on a packed sequence, and the final
    state is taken at each row's last real position; padded positions are 0.

    Rows are sorted by length and run in ``groups`` slices, each padded only to
    its own longest row. Packing itself is avoided: its backward pass on CPU
    fills a gradient of the whole packed batch at every time step, which made
    training several times slower.
    """

    def __init__(self, input_dim: int, hidden: int, *, groups: int = 4):
        super().__init__()
        self.fwd = nn.GRU(input_dim, hidden, batch_first=True)
        self.bwd = nn.GRU(input_dim, hidden, batch_first=True)
        self.groups = groups

    def _run(self, x: torch.Tensor, lengths: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
        b, t, _ = x.shape
        pos = torch.arange(t)[None].expand(b, t)  # (B, T)
        rev = torch.where(pos < lengths[:, None], lengths[:, None] - 1 - pos, pos)  # (B, T)
        out_f, _ = self.fwd(x)  # (B, T, H)
        x_rev = torch.gather(x, 1, rev[:, :, None].expand_as(x))  # (B, T, D)
        out_b_rev, _ = self.bwd(x_rev)  # (B, T, H)
        out_b = torch.gather(out_b_rev, 1, rev[:, :, None].expand_as(out_b_rev))  # (B, T, H)
        last = (lengths - 1)[:, None, None].expand(b, 1, out_f.shape[2])  # (B, 1, H)
        final = torch.cat([torch.gather(out_f, 1, last), torch.gather(out_b_rev, 1, last)],
                          dim=-1).squeeze(1)  # (B, 2H)
        valid = (pos < lengths[:, None])[:, :, None]  # (B, T, 1)
        return torch.cat([out_f, out_b], dim=-1) * valid, final  # (B, T, 2H), (B, 2H)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        b, t, _ = x.shape
        lengths = lengths.clamp(min=1, max=t)
        if b < 2 * self.groups:
            return self._run(x, lengths)
        order = torch.argsort(lengths)  # (B,)
        outs, finals = [], []
        for idx in torch.tensor_split(order, self.groups):
            m = int(lengths[idx].max())
            out, fin = self._run(x[idx, :m], lengths[idx])  # (g, m, 2H), (g, 2H)
            outs.append(F.pad(out, (0, 0, 0, t - m)))  # (g, T, 2H)
            finals.append(fin)
        inverse = torch.argsort(order)  # (B,)
        return (torch.cat(outs).index_select(0, inverse),  # (B, T, 2H)
                torch.cat(finals).index_select(0, inverse))  # (B, 2H)


class InstructionEncoder(nn.Module):
    def __init__(self, config: ModelConfig, vocab_size: int,
                 embeddings: torch.Tensor | None = None):
        super().__init__()
        self.embed = nn.Embedding(vocab_size, config.word_dim, padding_idx=0)
        if embeddings is not None:
            if tuple(embeddings.shape) != (vocab_size, config.word_dim):
                raise ModelBuildError(f"embeddings are {tuple(embeddings.shape)}, expected "
                                      f"({vocab_size}, {config.word_dim})")
            self.embed.weight.data.copy_(embeddings)
            self.embed.weight.requires_grad_(not config.freeze_embeddings)
        self.gru = BiGRU(config.word_dim, config.hidden)
        self.dropout = Dropout(config.dropout)

    def forward(self, words: torch.Tensor, lengths: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.embed(words)  # (B, T, D)
        out, final = self.gru(x, lengths)  # (B, T, 2H), (B, 2H)
        return self.dropout(out), self.dropout(final)


class GraphEncoder(nn.Module):
    def __init__(self, config: ModelConfig, vocab_size: int):
        super().__init__()
        self.embed = nn.Embedding(vocab_size, config.graph_dim, padding_idx=0)
        self.gru = BiGRU(3 * config.graph_dim, config.hidden)
        self.dropout = Dropout(config.dropout)

    def forward(self, triplets: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        b, length, _ = triplets.shape
        flat = triplets.reshape(b, length * 3)  # (B, 3L)
        uniq, inverse = torch.unique(flat, dim=0, return_inverse=True)  # (U, 3L), (B,)
        u_len = torch.zeros(uniq.shape[0], dtype=torch.long).scatter_(0, inverse, lengths)
        x = self.embed(uniq.reshape(-1, length, 3)).flatten(2)  # (U, L, 3G)
        out, _ = self.gru(x, u_len)  # (U, L, 2H)
        return self.dropout(out.index_select(0, inverse))  # (B, L, 2H)


class GraphToInstructionAttention(nn.Module):
    """Eqs. 2-3: one-way attention from each triplet to the words."""

    def __init__(self, hidden: int):
        super().__init__()
        self.w = nn.Linear(2 * hidden, 2 * hidden, bias=False)

    def forward(self, graph: torch.Tensor, words: torch.Tensor, word_mask: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        e = torch.bmm(self.w(graph), words.transpose(1, 2))  # (B, L, T)
        e = e.masked_fill(~word_mask[:, None, :], NEG_INF)
        a = torch.softmax(e, dim=-1)  # (B, L, T)
        r = torch.bmm(a, words)  # (B, L, 2H)
        return torch.cat([r, graph], dim=-1), a  # (B, L, 4H), (B, L, T)


class Decoder(nn.Module):
    """A GRU cell with additive attention over a context (Eqs. 5-7)."""

    def __init__(self, config: ModelConfig, context_dim: int, init_dim: int):
        super().__init__()
        h = config.hidden
        self.init = nn.Linear(init_dim, h)
        self.cell = nn.GRUCell(V + 1, h)
        self.w1 = nn.Linear(h, h, bias=False)
        self.w2 = nn.Linear(context_dim, h)
        self.v = nn.Linear(h, 1, bias=False)
        self.w3 = nn.Linear(context_dim + h, V)

    def start(self, context: torch.Tensor, context_mask: torch.Tensor, init: torch.Tensor
              ) -> State:
        return {"h": torch.tanh(self.init(init)),  # (B, H)
                "ctx": context, "keys": self.w2(context),  # (B, L, C), (B, L, H)
                "ctx_mask": context_mask}  # (B, L)

    def step(self, state: State, prev: torch.Tensor, allowed: torch.Tensor | None = None
             ) -> tuple[torch.Tensor, torch.Tensor, State]:
        del allowed  # twelve behaviors: every logit is computed
        x = F.one_hot(prev, V + 1).float()  # (R, V+1)
        h = self.cell(x, state["h"])  # (R, H)
        e = self.v(torch.tanh(self.w1(h)[:, None] + state["keys"])).squeeze(-1)  # (R, L)
        e = e.masked_fill(~state["ctx_mask"], NEG_INF)
        d = torch.softmax(e, dim=-1)  # (R, L)
        s = torch.bmm(d[:, None], state["ctx"]).squeeze(1)  # (R, C)
        logits = self.w3(torch.cat([s, h], dim=-1))  # (R, V)
        return logits, d, {**state, "h": h}


class Seq2Plan(nn.Module):
    """Every row of Table 3: the paper's model, its ablations and its baseline."""

    def __init__(self, config: ModelConfig, featurizer: Featurizer,
                 embeddings: torch.Tensor | None = None):
        super().__init__()
        if config.decoder != "behavior":
            raise ModelBuildError(f"Seq2Plan decodes behaviors, not {config.decoder!r}")
        self.config = config
        h = config.hidden
        self.instruction = InstructionEncoder(config, len(featurizer.words), embeddings)
        self.graph: GraphEncoder | None = None
        if config.use_graph:
            self.graph = GraphEncoder(config, len(featurizer.graph_tokens))
            self.attend = GraphToInstructionAttention(h)
            self.fc = nn.Sequential(nn.Linear(4 * h, h), nn.ReLU(), Dropout(config.dropout))
            self.decoder = Decoder(config, context_dim=h, init_dim=2 * h + config.graph_dim)
        else:
            self.decoder = Decoder(config, context_dim=2 * h, init_dim=2 * h)

    def encode_graph(self, batch: Batch) -> torch.Tensor:
        """The BiGRU encoding of the triplets ``(B, L, 2H)``; independent of the words."""
        if self.graph is None:
            raise ModelBuildError("this model takes no graph input (an Ablation row)")
        return self.graph(batch.triplets, batch.triplet_lengths)

    def _start(self, batch: Batch, graph_encoding: torch.Tensor | None = None) -> State:
        words, final = self.instruction(batch.words, batch.word_lengths)  # (B, T, 2H), (B, 2H)
        t = batch.words.shape[1]
        word_mask = torch.arange(t)[None] < batch.word_lengths[:, None]  # (B, T)
        if self.graph is None:
            return self.decoder.start(words, word_mask, final)
        g = graph_encoding if graph_encoding is not None else self.encode_graph(batch)
        f, _ = self.attend(g, words, word_mask)  # (B, L, 4H)
        c = self.fc(f)  # (B, L, H)
        triplet_mask = torch.arange(c.shape[1])[None] < batch.triplet_lengths[:, None]  # (B, L)
        init = torch.cat([final, self.graph.embed(batch.start_ids)], dim=-1)  # (B, 2H + G)
        return self.decoder.start(c, triplet_mask, init)

    def forward(self, batch: Batch, *, sampling_prob: float = 0.0,
                generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        if batch.target_behaviors is None:
            raise ValueError("forward needs a batch with targets (built from examples)")
        target = batch.target_behaviors  # (B, S)
        b, s = target.shape
        state = self._start(batch)
        constraint = BehaviorConstraint.start(batch.gt, batch.starts) if self.config.mask else None
        prev = torch.full((b,), GO, dtype=torch.long)
        steps = []
        for t in range(s):
            logits, _, state = self.decoder.step(state, prev)  # (B, V)
            gold = target[:, t].clamp(min=0)  # (B,) padding read as stop
            if constraint is not None:
                # The gold step stays allowed even where truncation dropped its edge.
                keep = F.one_hot(gold, V).bool() & (target[:, t] >= 0)[:, None]  # (B, V)
                logits = apply_mask(logits, constraint.allowed() | keep)
                constraint = constraint.advance(gold)
            steps.append(logits)
            prev = gold
            if sampling_prob > 0.0:
                sampled = torch.multinomial(torch.softmax(logits.detach(), -1), 1,
                                            generator=generator).squeeze(1)  # (B,)
                use = torch.rand(b, generator=generator) < sampling_prob
                prev = torch.where(use, sampled, gold)
        out = torch.stack(steps, dim=1)  # (B, S, V)
        loss = F.cross_entropy(out.reshape(-1, V), target.reshape(-1), ignore_index=IGNORE)
        return out, loss

    @torch.no_grad()
    def decode(self, batch: Batch, *, beam_size: int = 1,
               graph_encoding: torch.Tensor | None = None) -> list[Decoded]:
        state = self._start(batch, graph_encoding)
        constraint: Constraint = (BehaviorConstraint.start(batch.gt, batch.starts)
                                  if self.config.mask else NoConstraint(V, batch.size))
        hyps = make_search(beam_size).search(
            self.decoder.step, state, constraint, rows=batch.size,
            max_steps=self.config.max_decode_steps, start_token=GO)
        lengths = batch.triplet_lengths if self.graph is not None else batch.word_lengths
        verify = self.config.verify_max_changes if self.config.verify_dfs else None
        return [behavior_decoded(h, batch.graphs[r], batch.starts[r], memory=int(lengths[r]),
                                 attends_to="triplets" if self.graph is not None else "words",
                                 verify_changes=verify)
                for r, h in enumerate(hyps)]
