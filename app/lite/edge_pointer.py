"""The edge pointer's inference in NumPy, one request at a time.

Each function mirrors a module of :mod:`app.translator.models.edge_pointer` in eval mode
(no dropout), with the same weight names, so that the two read alike:
:func:`gru_cell` is ``nn.GRUCell``; :meth:`EdgePointerNet.encode_graph` is
``GraphEncoder``; :meth:`EdgePointerNet.start` and :meth:`EdgePointerNet.step`
are ``_start`` and ``step``; :func:`beam_search` is
:class:`app.translator.decode.BeamSearch` for one request, which with a beam of
one is the greedy search. Rows of the decoding state are the beams.

Arrays are float32, as the torch model runs. Shapes in comments: T words,
L triplets, N nodes, H hidden, R beams, K run choices.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.graph.behavioral import BehavioralGraph
from app.graph.behaviors import BEHAVIOR_INDEX, NEG_INF, STOP
from app.graph.triplets import TripletEncoding
from app.maps.schema import NODE_TYPES
from app.translator.config import ModelConfig
from app.translator.decoding.runtokens import RUN_CHOICES
from app.translator.featurizer import Featurizer
from app.translator.models.mapkeys import map_key, memory_slot
from app.translator.models.routes import RouteTable

__all__ = ["EdgePointerNet", "Hypothesis", "beam_search", "gru_cell"]

Array = np.ndarray
TYPE_INDEX = {t: i for i, t in enumerate(NODE_TYPES)}
CF = BEHAVIOR_INDEX["cf"]


def _sigmoid(x: Array) -> Array:
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # no overflow for large |x|


def _log_softmax(x: Array) -> Array:
    shifted = x - x.max(axis=-1, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(axis=-1, keepdims=True))


def _softmax(x: Array) -> Array:
    e = np.exp(x - x.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def gru_cell(gi: Array, gh: Array, h: Array) -> Array:
    """One GRU step from its input part ``gi = x W_ih^T + b_ih`` and hidden part
    ``gh = h W_hh^T + b_hh`` (gates r, z, n)."""
    size = h.shape[-1]
    rz = _sigmoid(gi[..., : 2 * size] + gh[..., : 2 * size])
    r, z = rz[..., :size], rz[..., size:]
    n = np.tanh(gi[..., 2 * size:] + r * gh[..., 2 * size:])
    out: Array = n + z * (h - n)  # (1 - z) * n + z * h
    return out


def _matmul(x: Array, wt: Array) -> Array:
    """``x (M, ..., D) @ wt (M, D, O)`` member by member: ``(M, ..., O)``."""
    m, d = x.shape[0], x.shape[-1]
    out: Array = np.matmul(x.reshape(m, -1, d), wt).reshape(*x.shape[:-1], wt.shape[-1])
    return out


def _same_memory(name: str, a: Array, b: Array) -> bool:
    """Whether two members hold the same memory buffer (``seen_maps`` lists the maps in
    the order training met them, which the seed shuffles)."""
    if name == "seen_maps":
        return set(a.tolist()) == set(b.tolist())
    return bool(np.array_equal(a, b))


def _required(config: ModelConfig) -> list[str]:
    """The weight names the forward pass reads (``graph.id_embed`` is optional)."""
    gru = ("weight_ih", "weight_hh", "bias_ih", "bias_hh")
    names = ["go", "seen_maps", "word_embed.weight", "graph.word_embed.weight",
             *(f"instruction.{d}.{g}_l0" for d in ("fwd", "bwd") for g in gru),
             *(f"graph.{e}_embed.weight" for e in ("type", "start", "memory", "behavior")),
             *(f"{m}.{p}" for m in ("graph.number_proj", "graph.edge_proj", "init", "query",
                                    "candidate", "stop.0", "stop.2", "words_att.key",
                                    "graph_att.key") for p in ("weight", "bias")),
             *(f"cell.{g}" for g in gru), "words_att.query.weight", "words_att.v.weight",
             "graph_att.query.weight", "graph_att.v.weight", "graph.messages.0.weight"]
    if config.cf_runs:
        names += ["run_embed.weight", "run_z.weight", "run_e.weight", "run_out.weight"]
    if config.count_attention:
        names += ["count_att.key.weight", "count_att.key.bias", "count_att.query.weight",
                  "count_att.v.weight", "run_c.weight"]
    if config.route_memory:
        names += ["route_keys", "route_counts", "route_support", "known_embed.weight",
                  "run_k.weight"]
    return names


@dataclass(frozen=True)
class Hypothesis:
    """A searched plan: cf-run (or edge) tokens without stop, score, attention per step."""

    tokens: list[int]
    score: float
    attention: list[Array]  # (L,) per step, the stop step included
    log_probs: list[Array]  # (V,) per step: the masked distribution the token came from


class EdgePointerNet:
    """The weights of a stored edge pointer, or of an ensemble of them, and the forward pass.

    Every weight carries a leading member axis M (1 for one model), and so does every
    activation, so that the members of an ensemble (:mod:`app.translator.models.ensemble`)
    step together in the same NumPy calls. What they share, the route and map
    memories learned from the same training data, is kept once.
    """

    def __init__(self, states: Sequence[dict[str, Array]], config: ModelConfig,
                 featurizer: Featurizer):
        for i, state in enumerate(states):
            missing = [k for k in _required(config) if k not in state]
            if missing:
                raise KeyError(", ".join(missing[:5]) + (f" (member {i})" if i else ""))
            vocab = state["word_embed.weight"].shape[0]
            if vocab != len(featurizer.words):
                raise ValueError(f"word_embed has {vocab} rows; vocab.json has "
                                 f"{len(featurizer.words)} words")
            if set(state) != set(states[0]):
                raise ValueError(f"member {i} has other weights than member 0")
        self.members = len(states)
        self.config = config
        self.featurizer = featurizer
        shared = [k for k, v in states[0].items() if v.dtype.kind != "f"]
        for name in shared:
            if any(not _same_memory(name, s[name], states[0][name]) for s in states[1:]):
                raise ValueError(f"the members' {name} differ: the members of an ensemble "
                                 "must be trained on the same data")
        self.shared = {k: states[0][k] for k in shared}
        self.w = {k: np.stack([s[k] for s in states]).astype(np.float32)
                  for k in states[0] if k not in self.shared}  # (M, ...)
        # Every matrix a layer multiplies by, as (M, in, out); embeddings stay (M, V, H).
        self.wt = {k: np.ascontiguousarray(np.swapaxes(v, -1, -2)) for k, v in self.w.items()
                   if v.ndim == 3 and (not k.endswith("embed.weight")
                                       or k == "known_embed.weight")}
        self.rounds = sum(1 for k in self.w if k.startswith("graph.messages.")
                          and k.endswith(".weight"))
        self.runs = config.cf_runs
        self.routes = (RouteTable.from_arrays(self.shared["route_keys"],
                                              self.shared["route_counts"],
                                              self.shared["route_support"])
                       if config.route_memory else None)
        self.seen_maps = {int(k) for k in self.shared["seen_maps"].tolist() if k >= 0}
        # Both directions of the instruction's GRU, for every member, step as one batch.
        directions, rows = ("fwd", "bwd"), 2 * self.members
        w_hh = np.stack([self.wt[f"instruction.{d}.weight_hh_l0"] for d in directions], 1)
        b_hh = np.stack([self.w[f"instruction.{d}.bias_hh_l0"] for d in directions], 1)
        self.bigru_hh = (w_hh.reshape(rows, *w_hh.shape[2:]),
                         b_hh.reshape(rows, -1))  # (2M, H, 3H), (2M, 3H)
        if self.routes is not None:  # the known-count embedding, through both of its uses
            self.known_run = np.matmul(self.w["known_embed.weight"], self.wt["run_k.weight"])

    def _linear(self, name: str, x: Array) -> Array:
        """``nn.Linear`` for every member: ``x (M, ..., in)`` → ``(M, ..., out)``."""
        out = _matmul(x, self.wt[f"{name}.weight"])
        bias = self.w.get(f"{name}.bias")
        if bias is None:
            return out
        result: Array = out + bias.reshape(self.members, *([1] * (x.ndim - 2)), -1)
        return result

    def _cell(self, name: str, x: Array, h: Array) -> Array:
        """An ``nn.GRUCell`` step for every member: ``x (M, R, in)``, ``h (M, R, H)``."""
        w, wt = self.w, self.wt
        return gru_cell(_matmul(x, wt[f"{name}.weight_ih"]) + w[f"{name}.bias_ih"][:, None],
                        _matmul(h, wt[f"{name}.weight_hh"]) + w[f"{name}.bias_hh"][:, None], h)

    def _bigru(self, x: Array) -> tuple[Array, Array]:
        """The instruction's ``BiGRU`` over ``x (M, T, D)``: outputs (M, T, 2H), final (M, 2H).

        Both directions of every member step together, as a batch of 2M: the backward
        GRU reads the words reversed, and its outputs are turned back to the words' order.
        """
        w, m = self.w, self.members
        gi = np.stack([_matmul(x, self.wt[f"instruction.{d}.weight_ih_l0"])
                       + w[f"instruction.{d}.bias_ih_l0"][:, None] for d in ("fwd", "bwd")], 1)
        gi[:, 1] = gi[:, 1, ::-1].copy()  # (M, 2, T, 3H): step t reads word t, and T-1-t back
        gi = gi.reshape(2 * m, *gi.shape[2:])  # (2M, T, 3H)
        w_hh, b_hh = self.bigru_hh  # (2M, H, 3H), (2M, 3H)
        size = w_hh.shape[1]
        h = np.zeros((2 * m, size), dtype=np.float32)
        out = np.empty((2 * m, x.shape[1], size), dtype=np.float32)
        for t in range(x.shape[1]):
            gh = np.matmul(h[:, None], w_hh)[:, 0] + b_hh  # (2M, 3H)
            h = gru_cell(gi[:, t], gh, h)
            out[:, t] = h
        both = out.reshape(m, 2, -1, size)
        enc = np.concatenate([both[:, 0], both[:, 1, ::-1]], -1)  # (M, T, 2H)
        return enc, h.reshape(m, 2 * size)

    def keeps_memory(self, graph: BehavioralGraph) -> bool:
        """Whether the map memory holds this map (a map seen in training)."""
        return map_key(graph) in self.seen_maps and self.config.memory_dropout < 1.0

    def encode_graph(self, graph: BehavioralGraph, encoding: TripletEncoding, start: str
                     ) -> dict[str, Array]:
        """Edge encodings ``(M, L, H)`` and what the decoder projects them to once: they
        depend on the map and start, not the words, so a cache can keep them."""
        w, words = self.w, self.featurizer.words
        nodes = graph.node_ids
        types = [TYPE_INDEX[graph.nodes[n].type] for n in nodes]
        numbers = [words.encode([n.rsplit("-", 1)[-1]])[0] if "-" in n else 1 for n in nodes]
        node = (w["graph.type_embed.weight"][:, types]
                + w["graph.start_embed.weight"][:, [int(n == start) for n in nodes]]
                + self._linear("graph.number_proj", w["graph.word_embed.weight"][:, numbers]))
        if "graph.id_embed.weight" in w:
            node = node + w["graph.id_embed.weight"][
                :, self.featurizer.graph_tokens.encode(list(nodes))]
        if self.keeps_memory(graph):
            key = map_key(graph)
            node = node + w["graph.memory_embed.weight"][:, [memory_slot(key, n) for n in nodes]]
        edges = [t.edge for t in encoding.triplets]
        src = np.array([graph.index[e.source] for e in edges], dtype=np.int64)  # (L,)
        dst = np.array([graph.index[e.target] for e in edges], dtype=np.int64)
        behavior = w["graph.behavior_embed.weight"][
            :, [BEHAVIOR_INDEX[e.behavior] for e in edges]]  # (M, L, H)
        every = slice(None)
        for r in range(self.rounds):
            msg = np.maximum(self._linear(f"graph.messages.{r}", np.concatenate(
                [node[:, src], behavior, node[:, dst]], -1)), 0.0)  # (M, L, H)
            incoming = np.zeros_like(node)  # (M, N, H)
            np.add.at(incoming, (every, dst), msg)  # type: ignore[arg-type]
            np.add.at(incoming, (every, src), msg)  # type: ignore[arg-type]
            node = self._cell(f"graph.updates.{r}", incoming, node)
        edges = np.tanh(self._linear("graph.edge_proj", np.concatenate(
            [node[:, src], behavior, node[:, dst]], -1)))
        return self._project(edges)

    def _project(self, edges: Array) -> dict[str, Array]:
        """The word-independent parts of the decoding state, each ``(M, L, H)``."""
        out = {"edges": edges, "edge_keys": self._linear("graph_att.key", edges),
               "edge_cands": self._linear("candidate", edges)}
        if self.runs:
            out["run_e"] = self._linear("run_e", edges)
        return out

    def known(self, graph: BehavioralGraph, encoding: TripletEncoding, start: str) -> Array:
        """``(L + 1, L)`` known cf counts between entry and exit edges: 0 unknown, 1 + k."""
        size = len(encoding.triplets)
        if self.routes is None or self.config.memory_dropout >= 1.0:
            return np.zeros((size + 1, max(size, 1)), dtype=np.int64)
        return self.routes.known(graph, encoding, start, map_key(graph)).matrix

    def start(self, word_ids: list[int], graph: dict[str, Array], known: Array | None
              ) -> dict[str, Any]:
        """The decoding state of one request (one row; :func:`beam_search` repeats it),
        from the words and :meth:`encode_graph`'s arrays."""
        enc, final = self._bigru(self.w["word_embed.weight"][:, word_ids])  # (M, T, 2H)
        return {
            "h": np.tanh(self._linear("init", final[:, None])),  # (M, 1, H)
            "ctx": enc.mean(1)[:, None],  # (M, 1, 2H)
            "enc": enc, "enc_keys": self._linear("words_att.key", enc),  # (M, T, H)
            **graph, "known": known,
            **({"count_keys": self._linear("count_att.key", enc)}
               if self.config.count_attention else {}),
        }

    def select_beams(self, state: dict[str, Any], index: Array) -> dict[str, Any]:
        """The decoding state of beams ``index``: per-beam rows picked, the rest shared."""
        return {name: (v[:, index] if name in ("h", "ctx") else v) for name, v in state.items()}

    def _attend(self, name: str, h: Array, keys: Array, values: Array) -> tuple[Array, Array]:
        q = _matmul(h, self.wt[f"{name}.query.weight"])  # (M, R, H)
        e = np.matmul(np.tanh(q[:, :, None] + keys[:, None]),
                      self.wt[f"{name}.v.weight"][:, None])[..., 0]  # (M, R, T)
        a = _softmax(e)
        return np.matmul(a, values), a  # (M, R, D), (M, R, T)

    def step(self, state: dict[str, Any], prev: Array, cols: Array | None = None
             ) -> tuple[Array, Array, dict[str, Any]]:
        """One decoding step for ``prev (R,)`` tokens: logits, attention ``(R, L)``, state.

        ``cols`` lists the edges worth scoring (those the mask allows for some row);
        the others get ``NEG_INF`` without being computed, which the mask would give
        them anyway. None scores every edge, as the torch model does. An ensemble's
        logits are the mean of its members' log-probabilities, and its attention
        their mean.
        """
        w, edges, m = self.w, state["edges"], self.members
        col = np.maximum(prev - 1, 0)
        run = col % RUN_CHOICES if self.runs else None
        if self.runs:
            col = col // RUN_CHOICES
        moved = (prev > 0)[:, None]
        x = np.where(moved, edges[:, col], w["go"][:, None])  # (M, R, H)
        if run is not None:
            x = x + w["run_embed.weight"][:, run] * moved
        h = self._cell("cell", np.concatenate([x, state["ctx"]], -1), state["h"])  # (M, R, H)
        ctx, _ = self._attend("words_att", h, state["enc_keys"], state["enc"])  # (M, R, 2H)
        gctx, gatt = self._attend("graph_att", h, state["edge_keys"], edges)  # (M, R, H)
        z = np.concatenate([h, ctx, gctx], -1)  # (M, R, 4H)
        n_edges, rows = edges.shape[1], len(prev)
        cols = np.arange(n_edges) if cols is None else cols  # (S,)
        q = self._linear("query", z)  # (M, R, H)
        scores = np.matmul(q, np.swapaxes(state["edge_cands"][:, cols], -1, -2))  # (M, R, S)
        known = None
        if self.routes is not None:
            entry = np.where(prev > 0, 1 + col, 0)
            known = state["known"][entry][:, cols]  # (R, S): 0 unknown, 1 + k
            scores = scores + np.take_along_axis(
                _matmul(q, self.wt["known_embed.weight"]),
                np.broadcast_to(known, (m, *known.shape)), -1)
        if self.runs:
            run_in = (self._linear("run_z", z)[:, :, None]
                      + state["run_e"][:, cols][:, None])  # (M, R, S, H)
            if "count_keys" in state:  # the count's own look at the words
                cctx, _ = self._attend("count_att", h, state["count_keys"], state["enc"])
                run_in = run_in + self._linear("run_c", cctx)[:, :, None]
            if known is not None:
                run_in = run_in + self.known_run[:, known]
            run_logp = _log_softmax(self._linear("run_out", np.tanh(run_in)))  # (M, R, S, K)
            if known is not None:  # a known count is the count
                forced = np.arange(RUN_CHOICES) == (np.maximum(known, 1) - 1)[..., None]
                exact = np.where(forced, 0.0, NEG_INF).astype(np.float32)
                run_logp = np.where((known > 0)[..., None], exact, run_logp)
            pairs = scores[..., None] + run_logp  # (M, R, S, K)
        else:
            pairs = scores[..., None]
        full = np.full((m, rows, n_edges, pairs.shape[-1]), NEG_INF, dtype=np.float32)
        full[:, :, cols] = pairs
        stop = self._linear("stop.2", np.tanh(self._linear("stop.0", z)))  # (M, R, 1)
        logits = np.concatenate([stop, full.reshape(m, rows, -1)], -1)  # (M, R, V)
        new = dict(state, h=h, ctx=ctx)
        if m == 1:
            return logits[0], gatt[0], new
        mean_logp: Array = _log_softmax(logits).mean(0)
        mean_att: Array = gatt.mean(0)
        return mean_logp, mean_att, new


@dataclass(frozen=True)
class Moves:
    """The tokens allowed at a node: stop, or (run, edge) leaving it (Eq. 8 for edges)."""

    src: Array  # (L,) node index
    dst: Array
    is_loop: Array  # (L,) cf self-loops (never the edge of a run token)
    has_loop: Array  # (N,) whether the node has a cf loop
    runs: bool

    @classmethod
    def of(cls, graph: BehavioralGraph, encoding: TripletEncoding, runs: bool) -> Moves:
        edges = [t.edge for t in encoding.triplets]
        src = np.array([graph.index[e.source] for e in edges], dtype=np.int64)
        dst = np.array([graph.index[e.target] for e in edges], dtype=np.int64)
        is_loop = np.array([e.behavior == "cf" and e.source == e.target for e in edges],
                           dtype=bool) if runs else np.zeros(len(edges), dtype=bool)
        has_loop = np.zeros(len(graph.node_ids), dtype=bool)
        has_loop[src[is_loop]] = True
        return cls(src, dst, is_loop, has_loop, runs)

    def allowed(self, current: Array) -> Array:
        """``(R, 1 + L * K)`` for the beams' current nodes ``(R,)``."""
        edges = (self.src[None] == current[:, None]) & ~self.is_loop[None]  # (R, L)
        if self.runs:
            by_run = (np.arange(RUN_CHOICES) == 0)[None, None] | self.has_loop[current][
                :, None, None]  # (R, 1, K)
            edges = (edges[:, :, None] & by_run).reshape(len(current), -1)
        return np.concatenate([np.ones((len(current), 1), dtype=bool), edges], 1)

    def leaving(self, current: Array) -> Array:
        """The edges (not loops) that leave any of the current nodes ``(R,)``."""
        out: Array = np.flatnonzero(np.isin(self.src, current) & ~self.is_loop)
        return out

    def advance(self, current: Array, tokens: Array) -> Array:
        col = np.maximum(tokens - 1, 0)
        if self.runs:
            col = col // RUN_CHOICES
        out: Array = np.where(tokens > 0, self.dst[col], current)
        return out


def beam_search(net: EdgePointerNet, state: dict[str, Any], graph: BehavioralGraph,
                encoding: TripletEncoding, start: str, *, beam_size: int, max_steps: int,
                moves: Moves | None = None) -> list[Hypothesis]:
    """The ``beam_size`` best plans, best first; finished beams extend only with stop.

    ``moves`` (:meth:`Moves.of` of the same graph and encoding) may come from a cache.
    """
    if moves is None:
        moves = Moves.of(graph, encoding, net.runs)
    k = beam_size
    state = net.select_beams(state, np.zeros(k, dtype=np.int64))  # the one row, k times
    scores = np.full(k, NEG_INF * 1e3)
    scores[0] = 0.0  # only the first beam is live at the first step
    done = np.zeros(k, dtype=bool)
    prev = np.zeros(k, dtype=np.int64)
    current = np.full(k, graph.index[start], dtype=np.int64)
    tokens = np.zeros((k, 0), dtype=np.int64)
    attention = np.zeros((k, 0, len(encoding.triplets)), dtype=np.float32)
    history: list[tuple[Array, Array]] = []  # per step: (parent beam of each beam, logp)
    for _ in range(max_steps):
        allowed = moves.allowed(current)  # (R, V)
        logits, att, state = net.step(state, prev, moves.leaving(current))
        logp = _log_softmax(logits + (~allowed) * np.float32(NEG_INF))
        forced = np.full(logp.shape[1], NEG_INF, dtype=logp.dtype)
        forced[STOP] = 0.0
        logp = np.where(done[:, None], forced[None], logp)  # (R, V)
        v = logp.shape[1]
        cand = (scores[:, None] + logp).reshape(-1)  # (R*V,)
        top = np.argsort(-cand, kind="stable")[:k]
        scores = cand[top]
        src, tok = top // v, top % v
        state = net.select_beams(state, src)
        current = moves.advance(current[src], tok)
        tokens = np.concatenate([tokens[src], tok[:, None]], 1)
        attention = np.concatenate([attention[src], att[src][:, None]], 1)
        history.append((src, logp))
        done = done[src] | (tok == STOP)
        prev = tok
        if done.all():
            break
    out = []
    for i in range(k):
        if scores[i] <= NEG_INF / 2:
            continue
        toks = tokens[i].tolist()
        n = toks.index(STOP) if STOP in toks else len(toks)
        steps = n + 1 if STOP in toks else n
        out.append(Hypothesis(toks[:n], float(scores[i]), list(attention[i, :steps]),
                              _log_probs(history, i)[:steps]))
    return out


def _log_probs(history: list[tuple[Array, Array]], beam: int) -> list[Array]:
    """The log-probability rows beam ``beam`` chose its tokens from, first step first."""
    rows = []
    for src, logp in reversed(history):
        beam = int(src[beam])
        rows.append(logp[beam])
    return rows[::-1]
