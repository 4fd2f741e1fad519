"""The edge-pointer translator: a decoder that points at the current node's outgoing edges.

This is navplan's own model, built on the paper's future-work ideas:

- the decoder chooses an *edge* leaving the node it is at (or stop), so every plan
  is valid by construction and the node path is exact, also on place-level maps
  where one behavior can lead to several places;
- nodes are encoded from what transfers between maps: their type, the number in
  their name (the word "3" for ``O-3``, embedded with the instruction's words) and
  whether the robot starts there, plus an optional map-specific id embedding;
- a graph encoder (rounds of message passing along the edges) gives each node
  the context of its neighbourhood before the edges are scored;
- a map memory: each node of a map seen in training gets a learned vector of its
  own (hashed from the map's structure and the node id), so the model can learn
  how far apart places are on a known map (how many ``cf`` steps). A map it has
  not seen gets none, and training drops the memory for a share of the examples
  so that the model also plans without it;
- a route memory (``route_memory``, :mod:`app.translator.models.routes`): the cf counts
  between entry and exit edges that training routes showed on a known map, or
  that the routes driven on a map (``NavMap.routes``) show, read as a feature of
  each candidate exit and as the count once the exit is chosen.

Two switches for the run count on new maps were tried and not kept (README, Results):
``count_attention`` (the count reads the words through an attention of its own) and
``free_count_loss`` (the count is also trained where the route memory forces it).

Modules read bottom-up: ``NodeFeatures`` → ``GraphEncoder`` → ``WordAttention``
→ ``EdgePointerModel``.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph
from app.maps.fingerprints import routes_fingerprint
from app.maps.schema import NODE_TYPES, NavMap
from app.translator.batch import IGNORE, Batch
from app.translator.config import ModelConfig
from app.translator.decoding.constraints import NEG_INF, STOP, edge_mask
from app.translator.decoding.paths import edge_decoded
from app.translator.decoding.runs import (
    RUN_CHOICES,
    RunConstraint,
    run_targets,
    runs_decoded,
    self_loops,
)
from app.translator.decoding.search import Decoded, EdgeConstraint, State, StepFunction, make_search
from app.translator.featurizer import _LRU, Featurizer
from app.translator.models.mapkeys import MEMORY_BUCKETS, map_key, memory_slot
from app.translator.models.routes import ROUTE_CAPACITY, KnownCounts, RouteTable
from app.translator.models.seq2plan import BiGRU

__all__ = ["EdgePointerModel", "GraphEncoder", "NodeFeatures", "search_edges"]

TYPE_INDEX = {t: i for i, t in enumerate(NODE_TYPES)}
N_BEHAVIORS = 13  # OUTPUT_VOCAB: stop + 12 behaviors
MAX_SEEN_MAPS = 4096  # how many training maps the memory can know
KNOWN_CACHE = 4096  # (map, start) pairs whose known route counts stay cached


def search_edges(step: StepFunction, state: State, batch: Batch, *, runs: bool,
                 beam_size: int, max_steps: int) -> list[Decoded]:
    """Search plans of edges (or cf-run tokens) under the mask, one per row of ``batch``."""
    start = RunConstraint.start if runs else EdgeConstraint.start
    hyps = make_search(beam_size).search(step, state, start(batch.gt, batch.starts),
                                         rows=batch.size, max_steps=max_steps,
                                         start_token=STOP)
    to_plan = runs_decoded if runs else edge_decoded
    return [to_plan(h, batch.encodings[r], batch.starts[r]) for r, h in enumerate(hyps)]


def _count_nll(free: torch.Tensor, gold: torch.Tensor) -> torch.Tensor:
    """``-log p(gold count)`` under ``free (R, L, K)`` (run log-probabilities per edge) for
    the rows whose ``gold (R,)`` cf-run token takes an edge: ``(n,)``."""
    takes = gold > 0  # stop is 0, padding -100
    token = gold[takes] - 1
    col, run = token // RUN_CHOICES, token % RUN_CHOICES
    return -free[takes.nonzero().flatten(), col, run]


class NodeFeatures:
    """Per-node input ids of a batch: type, name number (as a word), graph-token id, start."""

    def __init__(self, featurizer: Featurizer):
        self.featurizer = featurizer
        self._cache: dict[tuple[int, str], tuple[int, list[list[int]]]] = {}

    def _graph_ids(self, graph: BehavioralGraph) -> tuple[int, list[list[int]]]:
        cache_key = (id(graph), graph.id)
        hit = self._cache.get(cache_key)
        if hit is None:
            words, tokens = self.featurizer.words, self.featurizer.graph_tokens
            key = map_key(graph)
            rows = [
                [TYPE_INDEX[graph.nodes[n].type] for n in graph.node_ids],
                [words.encode([n.rsplit("-", 1)[-1]])[0] if "-" in n else 1
                 for n in graph.node_ids],
                tokens.encode(list(graph.node_ids)),
                [memory_slot(key, n) for n in graph.node_ids],
            ]
            hit = (key, rows)
            if len(self._cache) > 1024:
                self._cache.clear()
            self._cache[cache_key] = hit
        return hit

    def key(self, graph: BehavioralGraph) -> int:
        """The map's structure key (:func:`map_key`), cached."""
        return self._graph_ids(graph)[0]

    def __call__(self, batch: Batch) -> dict[str, torch.Tensor]:
        """Long tensors ``(B, N)`` named type, number, id, memory, start; ``keys (B,)``."""
        b, n = batch.size, batch.gt.num_nodes
        names = ("type", "number", "id", "memory")
        out = {k: torch.zeros(b, n, dtype=torch.long) for k in (*names, "start")}
        keys = torch.zeros(b, dtype=torch.long)
        for row in range(b):
            keys[row], rows = self._graph_ids(batch.graphs[row])
            for name, values in zip(names, rows, strict=True):
                out[name][row, : len(values)] = torch.tensor(values)
            out["start"][row, batch.gt.node_index[row][batch.starts[row]]] = 1
        out["keys"] = keys
        return out

    def keys(self, batch: Batch) -> torch.Tensor:
        """Each row's map structure key ``(B,)``."""
        return torch.tensor([self.key(g) for g in batch.graphs], dtype=torch.long)


class GraphEncoder(nn.Module):
    """Node states from their features, refined by message passing; then one vector per edge."""

    def __init__(self, config: ModelConfig, word_embed: nn.Embedding, n_graph_tokens: int,
                 rounds: int = 2, use_ids: bool = False):
        super().__init__()
        h = config.hidden
        self.word_embed = word_embed
        self.type_embed = nn.Embedding(len(NODE_TYPES), h)
        self.start_embed = nn.Embedding(2, h)
        self.number_proj = nn.Linear(config.word_dim, h)
        self.id_embed = nn.Embedding(n_graph_tokens, h) if use_ids else None
        self.memory_embed = nn.Embedding(MEMORY_BUCKETS, h, padding_idx=0)
        self.behavior_embed = nn.Embedding(N_BEHAVIORS, h)
        self.messages = nn.ModuleList([nn.Linear(3 * h, h) for _ in range(rounds)])
        self.updates = nn.ModuleList([nn.GRUCell(h, h) for _ in range(rounds)])
        self.edge_proj = nn.Linear(3 * h, h)
        self.dropout = nn.Dropout(config.dropout)

    def forward(self, feats: dict[str, torch.Tensor], batch: Batch) -> torch.Tensor:
        gt = batch.gt
        node = (self.type_embed(feats["type"]) + self.start_embed(feats["start"])
                + self.number_proj(self.word_embed(feats["number"])))  # (B, N, H)
        if self.id_embed is not None:
            node = node + self.id_embed(feats["id"])
        node = node + self.memory_embed(feats["memory"])
        b, n, h = node.shape
        edge_ok = (gt.beh >= 0)[..., None].float()  # (B, E, 1)
        behavior = self.behavior_embed(gt.beh.clamp(min=0))  # (B, E, H)
        src_idx = gt.src[..., None].expand(-1, -1, h)  # (B, E, H)
        dst_idx = gt.dst[..., None].expand(-1, -1, h)
        for message, update in zip(self.messages, self.updates, strict=True):
            src, dst = node.gather(1, src_idx), node.gather(1, dst_idx)  # (B, E, H)
            msg = torch.relu(message(torch.cat([src, behavior, dst], -1))) * edge_ok
            incoming = torch.zeros_like(node).scatter_add(1, dst_idx, msg)  # (B, N, H)
            incoming = incoming.scatter_add(1, src_idx, msg)
            node = update(incoming.reshape(b * n, h), node.reshape(b * n, h)).reshape(b, n, h)
        src, dst = node.gather(1, src_idx), node.gather(1, dst_idx)
        edges = torch.tanh(self.edge_proj(torch.cat([src, behavior, dst], -1)))  # (B, E, H)
        return self.dropout(edges)


class WordAttention(nn.Module):
    """Additive attention of the decoder state over the encoded instruction."""

    def __init__(self, hidden: int, memory: int):
        super().__init__()
        self.query = nn.Linear(hidden, hidden, bias=False)
        self.key = nn.Linear(memory, hidden)
        self.v = nn.Linear(hidden, 1, bias=False)

    def forward(self, h: torch.Tensor, keys: torch.Tensor, values: torch.Tensor,
                mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        e = self.v(torch.tanh(self.query(h)[:, None] + keys)).squeeze(-1)  # (R, M)
        a = torch.softmax(e.masked_fill(~mask, NEG_INF), dim=-1)  # (R, M)
        return torch.bmm(a[:, None], values).squeeze(1), a  # (R, D), (R, M)


class EdgePointerModel(nn.Module):
    """Instruction BiGRU + graph encoder + a GRU decoder that scores outgoing edges."""

    seen_maps: torch.Tensor
    route_keys: torch.Tensor
    route_counts: torch.Tensor
    route_support: torch.Tensor

    def __init__(self, config: ModelConfig, featurizer: Featurizer,
                 embeddings: torch.Tensor | None = None, *, rounds: int = 2,
                 use_ids: bool = False):
        super().__init__()
        self.config = config
        h, d = config.hidden, config.word_dim
        self.features = NodeFeatures(featurizer)
        self.word_embed = nn.Embedding(len(featurizer.words), d, padding_idx=0)
        if embeddings is not None:
            self.word_embed.weight.data.copy_(embeddings)
        self.instruction = BiGRU(d, h)
        self.graph = GraphEncoder(config, self.word_embed, len(featurizer.graph_tokens),
                                  rounds=rounds, use_ids=use_ids)
        self.init = nn.Linear(2 * h, h)
        self.cell = nn.GRUCell(h + 2 * h, h)
        self.words_att = WordAttention(h, 2 * h)
        self.graph_att = WordAttention(h, h)
        self.query = nn.Linear(4 * h, h)
        self.candidate = nn.Linear(h, h)
        self.stop = nn.Sequential(nn.Linear(4 * h, h), nn.Tanh(), nn.Linear(h, 1))
        self.go = nn.Parameter(torch.zeros(h))
        self.runs = config.cf_runs
        if self.runs:  # the count of cf loops before each chosen edge (decoding.runs)
            self.run_embed = nn.Embedding(RUN_CHOICES, h)
            self.run_z = nn.Linear(4 * h, h)
            self.run_e = nn.Linear(h, h, bias=False)
            self.run_out = nn.Linear(h, RUN_CHOICES)
        self.count_att = WordAttention(h, 2 * h) if config.count_attention else None
        if self.count_att is not None:
            self.run_c = nn.Linear(2 * h, h, bias=False)
        self.memory_dropout = config.memory_dropout
        self.route_memory = config.route_memory
        if self.route_memory:  # app.translator.models.routes: 0 unknown, 1 + k a known count k
            self.known_embed = nn.Embedding(RUN_CHOICES + 1, h, padding_idx=0)
            self.run_k = nn.Linear(h, h, bias=False)
            keys, counts, support = (torch.from_numpy(a) for a in RouteTable().to_arrays())
            self.register_buffer("route_keys", keys)
            self.register_buffer("route_counts", counts)
            self.register_buffer("route_support", support)
            self._routes: RouteTable | None = None
            self._known_cache = _LRU(KNOWN_CACHE)  # (map key, start) -> KnownCounts
            self.register_load_state_dict_post_hook(lambda module, _: module.forget_routes())
        # Structure keys of the maps seen in training (-1: empty); saved with the weights.
        self.register_buffer("seen_maps", torch.full((MAX_SEEN_MAPS,), -1, dtype=torch.long))
        self.dropout = nn.Dropout(config.dropout)

    def _remember(self, keys: torch.Tensor) -> None:
        seen = self.seen_maps
        new = torch.unique(keys[~torch.isin(keys, seen)])  # (K,)
        free = (seen < 0).nonzero().flatten()
        if len(new) > len(free):
            raise ValueError(f"the map memory holds {MAX_SEEN_MAPS} maps; training saw more")
        seen[free[: len(new)]] = new

    def learn_routes(self, examples: list[Example], maps: dict[str, NavMap]) -> int:
        """Fill the route memory from the training examples; returns how many keys it holds."""
        graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
        table = RouteTable.build(examples, graphs, {k: map_key(g) for k, g in graphs.items()})
        for buffer, value in zip((self.route_keys, self.route_counts, self.route_support),
                                 table.to_arrays(ROUTE_CAPACITY), strict=True):
            buffer.copy_(torch.from_numpy(value))
        self.forget_routes()
        self._routes = table
        return len(table)

    def forget_routes(self) -> None:
        """Drop what was derived from the route buffers (they were just replaced)."""
        self._routes = None
        self._known_cache = _LRU(KNOWN_CACHE)

    def _route_table(self) -> RouteTable:
        if self._routes is None:
            self._routes = RouteTable.from_arrays(self.route_keys.numpy(),
                                                  self.route_counts.numpy(),
                                                  self.route_support.numpy())
        return self._routes

    def _known(self, batch: Batch, keep: torch.Tensor | None) -> torch.Tensor:
        """``(B, L + 1, L)``: known cf counts between entry and exit edges (0 unknown).

        ``keep`` (training) says which rows read the memory; ``None`` means every row
        unless the memory is off. Training leaves out what only the row's own example
        taught the memory.
        """
        table = self._route_table()
        length = batch.gt.src.shape[1]
        out = torch.zeros(batch.size, length + 1, length, dtype=torch.long)
        if keep is None and self.memory_dropout >= 1.0:
            return out
        for row in range(batch.size):
            if keep is not None and not keep[row]:
                continue
            graph, start, enc = batch.graphs[row], batch.starts[row], batch.encodings[row]
            key = self.features.key(graph)
            cache_key = (key, start, routes_fingerprint(graph.map))
            cached: KnownCounts | None = self._known_cache.get(cache_key)
            if cached is None:
                cached = table.known(graph, enc, start, key)
                self._known_cache.put(cache_key, cached)
            own = (table.own_keys(batch.gold[row], graph, key)
                   if self.training and batch.gold is not None else frozenset())
            rows, cols, values = cached.cells(own)
            if rows:
                out[row, rows, cols] = torch.tensor(values, dtype=torch.long)
        return out

    def _keep(self, keys: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        """Which rows read the map memory ``(B,)``: a random share in training, else seen maps."""
        if self.training:
            self._remember(keys)
            return torch.rand(len(keys), generator=generator) >= self.memory_dropout
        keep = torch.isin(keys, self.seen_maps)  # unseen maps: no memory
        return keep & (self.memory_dropout < 1.0)

    def encode_graph(self, batch: Batch, generator: torch.Generator | None = None,
                     keep: torch.Tensor | None = None) -> torch.Tensor:
        """Edge encodings and what the decoder projects them to, side by side
        ``(B, L, P * H)`` (:meth:`_project`): they depend on the map and start, not the
        words, so a cache can keep them."""
        feats = self.features(batch)
        if keep is None:
            keep = self._keep(feats["keys"], generator)
        feats["memory"] = feats["memory"] * keep[:, None]
        return self._project(self.graph(feats, batch))

    def _project(self, edges: torch.Tensor) -> torch.Tensor:
        """``edges (B, L, H)`` with its attention keys, candidate vectors and (cf runs) its
        part of the run-count input."""
        parts = [edges, self.graph_att.key(edges), self.candidate(edges)]
        if self.runs:
            parts.append(self.run_e(edges))
        return torch.cat(parts, -1)

    def knows_map(self, graph: BehavioralGraph) -> bool:
        """Whether the map memory holds this map (it was seen in training)."""
        return bool(torch.isin(torch.tensor([map_key(graph)]), self.seen_maps))

    def _start(self, batch: Batch, graph_encoding: torch.Tensor | None,
               generator: torch.Generator | None = None) -> State:
        words = self.dropout(self.word_embed(batch.words))  # (B, T, D)
        enc, final = self.instruction(words, batch.word_lengths)  # (B, T, 2H), (B, 2H)
        enc = self.dropout(enc)
        wmask = batch.words != 0  # (B, T)
        # Which rows read the memories (B,); drawn here so that both memories agree.
        keep = (self._keep(self.features.keys(batch), generator) if graph_encoding is None
                else None)
        encoded = (graph_encoding if graph_encoding is not None
                   else self.encode_graph(batch, generator, keep))
        edges, edge_keys, edge_cands, *run_e = encoded.split(self.config.hidden, -1)
        mean = (enc * wmask[..., None]).sum(1) / wmask.sum(1, keepdim=True).clamp(min=1)
        return {
            "h": torch.tanh(self.init(final)),  # (B, H)
            "ctx": mean,  # (B, 2H) previous word context
            "enc": enc, "enc_keys": self.words_att.key(enc), "wmask": wmask,
            "edges": edges, "edge_keys": edge_keys, "edge_cands": edge_cands,  # (B, L, H)
            **({"run_e": run_e[0]} if self.runs else {}),
            "emask": batch.gt.beh >= 0,  # (B, L)
            **({"count_keys": self.count_att.key(enc)} if self.count_att is not None else {}),
            **({"known": self._known(batch, keep if self.training else None)}
               if self.route_memory else {}),
        }

    def step(self, state: State, prev: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, State]:
        """One decoding step: ``prev`` (R,) is 0 (start or stop) or 1 + an edge index."""
        edges = state["edges"]
        col = (prev - 1).clamp(min=0)
        if self.runs:
            col, run = col // RUN_CHOICES, col % RUN_CHOICES
        picked = edges.gather(1, col[:, None, None].expand(-1, 1, edges.shape[2])).squeeze(1)
        x = torch.where((prev > 0)[:, None], picked, self.go.expand_as(picked))  # (R, H)
        if self.runs:
            x = x + self.run_embed(run) * (prev > 0)[:, None]
        h = self.cell(torch.cat([x, state["ctx"]], -1), state["h"])  # (R, H)
        ctx, _ = self.words_att(h, state["enc_keys"], state["enc"], state["wmask"])  # (R, 2H)
        gctx, gatt = self.graph_att(h, state["edge_keys"], edges, state["emask"])  # (R, H)
        z = torch.cat([h, ctx, gctx], -1)  # (R, 4H)
        cands = state["edge_cands"]
        known = None
        if self.route_memory:  # counts known from training routes, from the entry edge
            entry = torch.where(prev > 0, 1 + col, torch.zeros_like(col))  # (R,)
            known_all = state["known"]
            known = known_all.gather(1, entry[:, None, None].expand(-1, 1, known_all.shape[2])
                                     ).squeeze(1)  # (R, L): 0 unknown, 1 + k
            cands = cands + F.embedding(known, self.known_embed.weight)  # (R, L, H)
        scores = torch.bmm(cands, self.query(z)[:, :, None]).squeeze(-1)  # (R, L)
        if self.runs:
            run_in = self.run_z(z)[:, None] + state["run_e"]  # (R, L, H)
            if self.count_att is not None:  # the count's own look at the words
                cctx, _ = self.count_att(h, state["count_keys"], state["enc"], state["wmask"])
                run_in = run_in + self.run_c(cctx)[:, None]
            if known is not None:  # row 0 of known_embed (unknown) is zero
                run_in = run_in + F.embedding(known, self.run_k(self.known_embed.weight))
            run_logp = torch.log_softmax(self.run_out(torch.tanh(run_in)), dim=-1)  # (R, L, K)
            free = run_logp  # what the words alone give, before the memory forces it
            if known is not None:  # a known count is the count
                forced = F.one_hot((known - 1).clamp(min=0), RUN_CHOICES).bool()  # (R, L, K)
                exact = torch.where(forced, 0.0, NEG_INF)
                run_logp = torch.where((known > 0)[..., None], exact, run_logp)
            pairs = scores[:, :, None] + run_logp  # (R, L, K)
            scores = pairs.reshape(pairs.shape[0], -1)  # (R, L*K)
        logits = torch.cat([self.stop(z), scores], -1)  # (R, 1 + L) or (R, 1 + L*K)
        new_state = dict(state, h=h, ctx=ctx)
        if self.training and self.config.free_count_loss:  # (it needs cf runs)
            new_state["free_counts"] = free  # (R, L, K), read by forward's second loss
        return logits, gatt, new_state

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
        state = self._start(batch, None, generator)
        gt, targets = batch.gt, batch.target_edges
        constraint = RunConstraint.start(gt, batch.starts) if self.runs else None
        if self.runs:
            targets = run_targets(targets, self_loops(gt)[0])  # (B, S')
        current = torch.tensor([gt.node_index[r][s] for r, s in enumerate(batch.starts)])
        prev = torch.zeros(batch.size, dtype=torch.long)
        steps, free_nll = [], []
        for t in range(targets.shape[1]):
            logits, _, state = self.step(state, prev)
            if "free_counts" in state:
                free_nll.append(_count_nll(state.pop("free_counts"), targets[:, t]))
            allowed = constraint.allowed() if constraint else edge_mask(gt, current)  # (B, V)
            steps.append(logits.masked_fill(~allowed, NEG_INF))
            gold = targets[:, t]
            choice = torch.where(gold == IGNORE, torch.full_like(gold, STOP), gold)
            if constraint:
                constraint = constraint.advance(choice)
            else:
                current = gt.follow(current, choice)
            prev = choice
        logits = torch.stack(steps, 1)  # (B, S, 1 + L)
        loss = F.cross_entropy(logits.reshape(-1, logits.shape[-1]), targets.reshape(-1),
                               ignore_index=IGNORE)
        if free_nll:
            nll = torch.cat(free_nll)
            if len(nll):
                loss = loss + self.config.free_count_loss * nll.mean()
        return logits, loss

    @torch.no_grad()
    def decode(self, batch: Batch, *, beam_size: int = 1,
               graph_encoding: torch.Tensor | None = None) -> list[Decoded]:
        return search_edges(self.step, self._start(batch, graph_encoding), batch,
                            runs=self.runs, beam_size=beam_size,
                            max_steps=self.config.max_decode_steps)

    def extra_state(self) -> dict[str, Any]:
        return {"rounds": len(self.graph.messages), "use_ids": self.graph.id_embed is not None}
