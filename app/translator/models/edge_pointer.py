"""The edge-pointer translator: a decoder that points at the current node's outgoing edges.

This is navplan's own model, built on the paper's future-work ideas:

- the decoder chooses an *edge* leaving the node it is at (or stop), so every plan
  is valid by construction and the node path is exact, also on place-level maps
  where one behavior can lead to several places;
- the map side (:mod:`.edge_encoder`) encodes nodes from what transfers between
  maps, refines them by message passing and gives one vector per edge;
- a map memory: each node of a map seen in training gets a learned vector of its
  own (hashed from the map's structure and the node id), so the model can learn
  how far apart places are on a known map (how many ``cf`` steps). A map it has
  not seen gets none, and training drops the memory for a share of the examples
  so that the model also plans without it;
- a route memory (``route_memory``, :mod:`.routes`): the cf counts between entry
  and exit edges that training routes showed on a known map, or that the routes
  driven on a map (``NavMap.routes``) show, read as a feature of each candidate
  exit and as the count once the exit is chosen.

Decoding runs in three stages that read and return tensors only, so that they
export as they are (:mod:`app.translator.compiled`): :meth:`EdgePointerModel.edge_states`
(map and start), :meth:`EdgePointerModel.word_states` (instruction) and
:meth:`EdgePointerModel.step`. What is not tensor math (node ids, the memories'
look-ups) is done around them in Python, once for every engine.

Modules read bottom-up: ``WordAttention`` → ``EdgePointerModel``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import torch
import torch.nn.functional as F
from torch import nn

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph
from app.maps.schema import NavMap
from app.translator.batch import IGNORE, Batch
from app.translator.config import ModelConfig
from app.translator.decoding.constraints import (
    NEG_INF,
    STOP,
    EdgeConstraint,
    RunConstraint,
    run_targets,
    self_loops,
)
from app.translator.decoding.decoded import Decoded, edge_decoded, runs_decoded
from app.translator.decoding.runtokens import RUN_CHOICES
from app.translator.decoding.search import (
    BeamPickFunction,
    PickFunction,
    State,
    StepFunction,
    make_search,
)
from app.translator.featurizer import Featurizer
from app.translator.models.attention import EDGE_ATTENTION, Attention, WordAttention
from app.translator.models.edge_encoder import EdgeEncoder, NodeFeatures
from app.translator.models.mapkeys import map_key
from app.translator.models.route_memory import RouteMemory
from app.translator.models.seq2plan import BiGRU

__all__ = ["DecodingStages", "EdgePointerModel", "WordAttention", "plan_edges", "search_edges"]

MAX_SEEN_MAPS = 4096  # how many training maps the memory can know
EDGE_INPUTS = ("type", "number", "memory", "start", "src", "beh", "dst")
WORD_STATES = ("h", "ctx", "enc", "enc_keys", "wmask")


def search_edges(step: StepFunction, state: State, batch: Batch, *, runs: bool,
                 beam_size: int, max_steps: int, pick: PickFunction | None = None,
                 beam: BeamPickFunction | None = None) -> list[Decoded]:
    """Search plans of edges (or cf-run tokens) under the mask, one per row of ``batch``;
    ``pick`` and ``beam`` are greedy and beam steps compiled around ``step``, if the
    stages have them."""
    start = RunConstraint.start if runs else EdgeConstraint.start
    hyps = make_search(beam_size, pick, beam).search(step, state, start(batch.gt, batch.starts),
                                               rows=batch.size, max_steps=max_steps,
                                               start_token=STOP)
    to_plan = runs_decoded if runs else edge_decoded
    return [to_plan(h, batch.encodings[r], batch.starts[r]) for r, h in enumerate(hyps)]


def _columns(t: torch.Tensor, dim: int, cols: torch.Tensor | None) -> torch.Tensor:
    """The edge columns ``cols`` of ``t`` along ``dim``; every one when ``cols`` is None."""
    return t if cols is None else t.index_select(dim, cols)


class DecodingStages(Protocol):
    """The three tensor stages of decoding: the model itself, an ensemble, or the same
    stages exported and compiled (:class:`app.translator.compiled.CompiledStages`)."""

    def edge_states(self, type: torch.Tensor, number: torch.Tensor, memory: torch.Tensor,
                    start: torch.Tensor, src: torch.Tensor, beh: torch.Tensor,
                    dst: torch.Tensor) -> torch.Tensor: ...

    def word_states(self, words: torch.Tensor, lengths: torch.Tensor
                    ) -> tuple[torch.Tensor, ...]: ...

    def step(self, state: State, prev: torch.Tensor, allowed: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, State]: ...


def gru_cell(cell: nn.GRUCell, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """``cell(x, h)``, written out on its weights: the gates split at fixed sizes, so that a
    run of steps traced whole (:class:`~app.translator.decoding.search.GreedyRun`) exports
    (``nn.GRUCell``'s own chunk needs a size the exporter loses after the first step)."""
    i_r, i_z, i_n = F.linear(x, cell.weight_ih, cell.bias_ih).split(cell.hidden_size, 1)
    h_r, h_z, h_n = F.linear(h, cell.weight_hh, cell.bias_hh).split(cell.hidden_size, 1)
    r, z = torch.sigmoid(i_r + h_r), torch.sigmoid(i_z + h_z)
    n = torch.tanh(i_n + r * h_n)
    return n + z * (h - n)  # (1 - z) * n + z * h


class EdgePointerModel(nn.Module):
    """Instruction BiGRU + edge encoder + a GRU decoder that scores outgoing edges."""

    seen_maps: torch.Tensor

    def __init__(self, config: ModelConfig, featurizer: Featurizer,
                 embeddings: torch.Tensor | None = None):
        super().__init__()
        self.config = config
        h, d = config.hidden, config.word_dim
        self.features = NodeFeatures(featurizer)
        self.word_embed = nn.Embedding(len(featurizer.words), d, padding_idx=0)
        if embeddings is not None:
            self.word_embed.weight.data.copy_(embeddings)
        self.instruction = BiGRU(d, h)
        self.graph = EdgeEncoder(config, self.word_embed)
        self.init = nn.Linear(2 * h, h)
        self.cell = nn.GRUCell(h + 2 * h, h)
        self.words_att = WordAttention(h, 2 * h)
        self.graph_att: Attention = EDGE_ATTENTION[config.edge_attention](h, h)
        self.query = nn.Linear(4 * h, h)
        self.candidate = nn.Linear(h, h)
        self.stop = nn.Sequential(nn.Linear(4 * h, h), nn.Tanh(), nn.Linear(h, 1))
        self.go = nn.Parameter(torch.zeros(h))
        self.runs = config.cf_runs
        if self.runs:  # the count of cf loops before each chosen edge (decoding.runtokens)
            self.run_embed = nn.Embedding(RUN_CHOICES, h)
            self.run_z = nn.Linear(4 * h, h)
            self.run_e = nn.Linear(h, h, bias=False)
            self.run_out = nn.Linear(h, RUN_CHOICES)
        self.memory_dropout = config.memory_dropout
        self.routes = RouteMemory(self) if config.route_memory else None
        if self.routes is not None:  # 0 unknown, 1 + k a known count k
            self.known_embed = nn.Embedding(RUN_CHOICES + 1, h, padding_idx=0)
            self.run_k = nn.Linear(h, h, bias=False)
        # Structure keys of the maps seen in training (-1: empty); saved with the weights.
        self.register_buffer("seen_maps", torch.full((MAX_SEEN_MAPS,), -1, dtype=torch.long))
        self.dropout = nn.Dropout(config.dropout)

    # -- the memories: which rows read them ------------------------------------------------

    def _remember(self, keys: torch.Tensor) -> None:
        seen = self.seen_maps
        new = torch.unique(keys[~torch.isin(keys, seen)])  # (K,)
        free = (seen < 0).nonzero().flatten()
        if len(new) > len(free):
            raise ValueError(f"the map memory holds {MAX_SEEN_MAPS} maps; training saw more")
        seen[free[: len(new)]] = new

    def keep_memory(self, batch: Batch, generator: torch.Generator | None = None
                    ) -> torch.Tensor:
        """Which rows read the memories ``(B,)``: a random share in training, else the rows
        on maps seen in training."""
        keys = self.features.keys(batch)
        if self.training:
            self._remember(keys)
            return torch.rand(len(keys), generator=generator) >= self.memory_dropout
        keep = torch.isin(keys, self.seen_maps)  # unseen maps: no memory
        return keep & (self.memory_dropout < 1.0)

    def knows_map(self, graph: BehavioralGraph) -> bool:
        """Whether the map memory holds this map (it was seen in training)."""
        return bool(torch.isin(torch.tensor([map_key(graph)]), self.seen_maps))

    # -- the three tensor stages -----------------------------------------------------------

    def edge_states(self, type: torch.Tensor, number: torch.Tensor, memory: torch.Tensor,
                    start: torch.Tensor, src: torch.Tensor, beh: torch.Tensor,
                    dst: torch.Tensor) -> torch.Tensor:
        """Edge encodings and what the decoder projects them to, stacked ``(B, P, L, H)``:
        they depend on the map and start, not the words, so a cache can keep them. Parts
        first, so that each part of one row is contiguous as it is."""
        edges = self.graph(type, number, memory, start, src, beh, dst)  # (B, L, H)
        parts = [edges, self.graph_att.key(edges), self.candidate(edges)]
        if self.runs:
            parts.append(self.run_e(edges))
        return torch.stack(parts, 1)

    def word_states(self, words: torch.Tensor, lengths: torch.Tensor
                    ) -> tuple[torch.Tensor, ...]:
        """The decoder's start from the words ``(B, T)``, in the order of ``WORD_STATES``."""
        embedded = self.dropout(self.word_embed(words))  # (B, T, D)
        enc, final = self.instruction(embedded, lengths)  # (B, T, 2H), (B, 2H)
        enc = self.dropout(enc)
        wmask = words != 0  # (B, T)
        mean = (enc * wmask[..., None]).sum(1) / wmask.sum(1, keepdim=True).clamp(min=1)
        return (torch.tanh(self.init(final)), mean, enc, self.words_att.key(enc), wmask)

    def step(self, state: State, prev: torch.Tensor, allowed: torch.Tensor | None = None
             ) -> tuple[torch.Tensor, torch.Tensor, State]:
        """One decoding step: ``prev`` (R,) is 0 (start or stop) or 1 + a token's edge.

        With ``allowed (R, V)`` (the constraint's mask), only the edges some row may take
        are scored; the others get ``NEG_INF``, as the mask would give them.
        """
        edges = state["edges"]
        col = (prev - 1).clamp(min=0)
        if self.runs:
            col, run = col // RUN_CHOICES, col % RUN_CHOICES
        hidden = self.config.hidden  # a constant, not a traced size: the export needs it fixed
        picked = edges.gather(1, col[:, None, None].expand(-1, 1, hidden)).squeeze(1)
        x = torch.where((prev > 0)[:, None], picked, self.go.expand_as(picked))  # (R, H)
        if self.runs:
            x = x + self.run_embed(run) * (prev > 0)[:, None]
        h = gru_cell(self.cell, torch.cat([x, state["ctx"]], -1), state["h"])  # (R, H)
        ctx, _ = self.words_att(h, state["enc_keys"], state["enc"], state["wmask"])  # (R, 2H)
        gctx, gatt = self.graph_att(h, state["edge_keys"], edges, state["emask"])  # (R, H)
        z = torch.cat([h, ctx, gctx], -1)  # (R, 4H)
        length = edges.shape[1]
        cols = self._scored(allowed, length)  # (C,) the edges worth scoring; None: all
        cands = _columns(state["edge_cands"], 1, cols)  # (R, C, H)
        known = None
        if self.routes is not None:  # counts known from routes, from the entry edge
            entry = torch.where(prev > 0, 1 + col, torch.zeros_like(col))  # (R,)
            known_all = _columns(state["known"], 2, cols)  # (R, L + 1, C)
            known = known_all.gather(1, entry[:, None, None].expand(-1, 1, known_all.shape[2])
                                     ).squeeze(1)  # (R, C): 0 unknown, 1 + k
            cands = cands + F.embedding(known, self.known_embed.weight)  # (R, C, H)
        scores = torch.bmm(cands, self.query(z)[:, :, None]).squeeze(-1)[..., None]  # (R, C, 1)
        if self.runs:
            scores = self._run_scores(z, scores, _columns(state["run_e"], 1, cols), known)
        full = scores if cols is None else torch.full(  # (R, L, K)
            (scores.shape[0], length, scores.shape[2]), NEG_INF).scatter(
                1, cols[None, :, None].expand_as(scores), scores)
        logits = torch.cat([self.stop(z), full.flatten(1)], -1)  # (R, 1 + L) or (R, 1 + L*K)
        return logits, gatt, dict(state, h=h, ctx=ctx)

    def _scored(self, allowed: torch.Tensor | None, length: int) -> torch.Tensor | None:
        """The edge columns some row may take under ``allowed (R, V)``; None (every one)
        without."""
        if allowed is None:
            return None
        per_edge = allowed[:, 1:].reshape(allowed.shape[0], length, -1)  # (R, L, K)
        return per_edge.any(2).any(0).nonzero().flatten()  # (C,)

    def _run_scores(self, z: torch.Tensor, scores: torch.Tensor, run_e: torch.Tensor,
                    known: torch.Tensor | None) -> torch.Tensor:
        """Edge ``scores (R, C, 1)`` joined to each run count: ``(R, C, K)``."""
        run_in = self.run_z(z)[:, None] + run_e  # (R, C, H)
        if known is not None:  # row 0 of known_embed (unknown) is zero
            run_in = run_in + F.embedding(known, self.run_k(self.known_embed.weight))
        run_logp = torch.log_softmax(self.run_out(torch.tanh(run_in)), dim=-1)  # (R, L, K)
        if known is not None:  # a known count is the count
            forced = F.one_hot((known - 1).clamp(min=0), RUN_CHOICES).bool()  # (R, L, K)
            exact = torch.where(forced, 0.0, NEG_INF)
            run_logp = torch.where((known > 0)[..., None], exact, run_logp)
        return scores + run_logp  # (R, C, K)

    # -- around the stages: inputs and state ------------------------------------------------

    def edge_inputs(self, batch: Batch, keep: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The inputs of :meth:`edge_states`, in the order of ``EDGE_INPUTS``."""
        feats = self.features(batch, keep)
        return tuple(feats[name] for name in EDGE_INPUTS)

    def decoding_state(self, batch: Batch, words: Sequence[torch.Tensor],
                       encoded: torch.Tensor, keep: torch.Tensor | None,
                       known: torch.Tensor | None = None) -> State:
        """The first decoding state from :meth:`word_states` and :meth:`edge_states`;
        ``keep`` (training) says which rows read the route memory; ``known`` is its
        look-up when another model with the same memory made it (an ensemble's)."""
        # Contiguous parts (a strided view costs the compiled step a copy at every step);
        # those of one row already are.
        edges, edge_keys, edge_cands, *run_e = (part.contiguous() for part in encoded.unbind(1))
        state = dict(zip(WORD_STATES, words, strict=True))
        state.update(edges=edges, edge_keys=edge_keys, edge_cands=edge_cands,
                     emask=batch.gt.beh >= 0)  # (B, L, H) each; (B, L)
        if self.runs:
            state["run_e"] = run_e[0]
        if known is not None:
            state["known"] = known
        elif self.routes is not None:  # (B, L + 1, L)
            state["known"] = self.routes.known(batch, keep if self.training else None,
                                               off=self.memory_dropout >= 1.0,
                                               leave_out_own=self.training)
        return state

    def learn_routes(self, examples: Sequence[Example], maps: Mapping[str, NavMap]) -> int:
        """Fill the route memory from the training examples; returns how many keys it holds."""
        if self.routes is None:
            raise ValueError("this model has no route memory (route_memory=False)")
        return self.routes.learn(examples, maps)

    def initial_state(self, batch: Batch) -> State:
        """The first decoding state of an inference batch, for stepping by hand."""
        words = self.word_states(batch.words, batch.word_lengths)
        return self.decoding_state(batch, words, self.encode_graph(batch), None)

    def encode_graph(self, batch: Batch) -> torch.Tensor:
        """:meth:`edge_states` of the batch, each row reading the map memory if it knows the
        map: ``(B, P, L, H)``."""
        return self.edge_states(*self.edge_inputs(batch, self.keep_memory(batch)))

    def forward(self, batch: Batch, *, sampling_prob: float = 0.0,
                generator: torch.Generator | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """Teacher-forced logits ``(B, S, 1 + L)`` and the mean cross-entropy.

        Scheduled sampling does not apply: once a sampled edge leaves the gold
        path, the gold edge no longer leaves the current node.
        """
        del sampling_prob
        if batch.target_edges is None:
            raise ValueError("forward needs a batch with gold plans (target_edges)")
        keep = self.keep_memory(batch, generator)  # both memories read the same rows
        encoded = self.edge_states(*self.edge_inputs(batch, keep))
        state = self.decoding_state(batch, self.word_states(batch.words, batch.word_lengths),
                                    encoded, keep)
        gt, targets = batch.gt, batch.target_edges
        constraint = (RunConstraint.start if self.runs else EdgeConstraint.start)(
            gt, batch.starts)
        if self.runs:
            targets = run_targets(targets, self_loops(gt)[0])  # (B, S')
        prev = torch.zeros(batch.size, dtype=torch.long)
        steps = []
        for t in range(targets.shape[1]):
            allowed = constraint.allowed()  # (B, V)
            logits, _, state = self.step(state, prev, allowed)
            steps.append(logits.masked_fill(~allowed, NEG_INF))
            gold = targets[:, t]
            prev = torch.where(gold == IGNORE, torch.full_like(gold, STOP), gold)
            constraint = constraint.advance(prev)
        logits = torch.stack(steps, 1)  # (B, S, 1 + L)
        loss = F.cross_entropy(logits.reshape(-1, logits.shape[-1]), targets.reshape(-1),
                               ignore_index=IGNORE)
        return logits, loss

    @torch.no_grad()
    def decode(self, batch: Batch, *, beam_size: int = 1,
               graph_encoding: torch.Tensor | None = None) -> list[Decoded]:
        return plan_edges(self, self, batch, beam_size=beam_size, graph_encoding=graph_encoding)


def plan_edges(model: EdgePointerModel | EnsembleLike, stages: DecodingStages, batch: Batch,
               *, beam_size: int, graph_encoding: torch.Tensor | None = None) -> list[Decoded]:
    """Decode ``batch`` with ``stages`` (the model's own, or compiled from them): the one
    decoding path of every engine. ``graph_encoding`` is :meth:`edge_states`' output when a
    cache holds it."""
    if graph_encoding is None:
        graph_encoding = stages.edge_states(*model.edge_inputs(batch,
                                                               model.keep_memory(batch)))
    words = stages.word_states(batch.words, batch.word_lengths)
    state = model.decoding_state(batch, words, graph_encoding, None)
    return search_edges(stages.step, state, batch, runs=model.config.cf_runs,
                        beam_size=beam_size, max_steps=model.config.max_decode_steps,
                        pick=getattr(stages, "greedy_pick", None),  # compiled stages
                        beam=getattr(stages, "beam_pick", None))


class EnsembleLike(Protocol):
    """What :func:`plan_edges` needs of a model besides its stages."""

    config: ModelConfig

    def keep_memory(self, batch: Batch) -> torch.Tensor: ...

    def edge_inputs(self, batch: Batch, keep: torch.Tensor) -> tuple[torch.Tensor, ...]: ...

    def decoding_state(self, batch: Batch, words: Sequence[torch.Tensor],
                       encoded: torch.Tensor, keep: torch.Tensor | None) -> State: ...
