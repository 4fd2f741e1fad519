"""An ensemble of edge pointers: several trained members that decode one plan together.

Members are runs of one row that differ only in their seed. So they share the
featurizer and the model configuration, and each has learned its own weights.
At every decoding step, each member scores the allowed tokens. The ensemble
takes the mean of the members' log-probabilities, a geometric mean of their
distributions that the search normalises again under the mask. Greedy and beam
search then run unchanged (:mod:`app.translator.decoding.search`).

An ensemble is stored as one model folder (:mod:`app.translator.store.folder`): the
members' weights in one state dict under ``members.<i>.``, and ``"members": n``
in ``config.json``. It is built from finished members, not trained
(:mod:`app.translator.training.members`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import torch
from torch import nn

from app.translator.batch import Batch
from app.translator.config import MAX_MEMBERS, ModelConfig
from app.translator.decoding.decoded import Decoded
from app.translator.decoding.search import State
from app.translator.errors import ModelBuildError
from app.translator.models.edge_pointer import EdgePointerModel, plan_edges

__all__ = ["MAX_MEMBERS", "EnsembleModel"]


def _split(state: State, members: int) -> list[State]:
    """A merged decoding state (keys ``"<i>:<name>"``) as one state per member."""
    out: list[State] = [{} for _ in range(members)]
    for key, value in state.items():
        i, name = key.split(":", 1)
        out[int(i)][name] = value
    return out


def _merge(states: Sequence[State]) -> State:
    return {f"{i}:{name}": value for i, s in enumerate(states) for name, value in s.items()}


class EnsembleModel(nn.Module):
    """Edge-pointer members that decode as one (built by :func:`ensemble_of` or the store).

    It offers the edge pointer's three decoding stages (:class:`DecodingStages`), each
    running every member, so that every engine decodes an ensemble as it decodes one
    model (:func:`plan_edges`).
    """

    def __init__(self, members: Sequence[nn.Module]):
        super().__init__()
        if not 2 <= len(members) <= MAX_MEMBERS:
            raise ModelBuildError(f"an ensemble needs 2 to {MAX_MEMBERS} members, "
                                  f"got {len(members)}")
        if not all(isinstance(m, EdgePointerModel) for m in members):
            raise ModelBuildError("ensembles are built of edge-pointer models only")
        configs = {cast(EdgePointerModel, m).config for m in members}
        if len(configs) != 1:
            raise ModelBuildError("the members of an ensemble must share one model config")
        self.config: ModelConfig = next(iter(configs))
        self.members = nn.ModuleList(members)

    def check_shared_memory(self) -> None:
        """The members must hold the same memories (they learned them from the same data):
        decoding reads them once for all."""
        first = self.each[0]
        for member in self.each[1:]:
            for name, mine in member.named_buffers():
                theirs = first.get_buffer(name)
                same = (set(mine.tolist()) == set(theirs.tolist()) if name == "seen_maps"
                        else torch.equal(mine, theirs))
                if not same:
                    raise ModelBuildError(f"the members' {name} differ: the members of an "
                                          "ensemble must be trained on the same data")

    @property
    def each(self) -> list[EdgePointerModel]:
        return [cast(EdgePointerModel, m) for m in self.members]

    def forward(self, batch: Batch, **_: object) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError("an ensemble is not trained: train its members "
                                  "(navplan train or navplan table3), then join them "
                                  "with navplan ensemble")

    def keep_memory(self, batch: Batch) -> torch.Tensor:
        """The members learned their memories from the same data: the first one decides."""
        return self.each[0].keep_memory(batch)

    def edge_inputs(self, batch: Batch, keep: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return self.each[0].edge_inputs(batch, keep)

    def edge_states(self, *inputs: torch.Tensor) -> torch.Tensor:
        """The members' edge states one after another ``(B, n * P, L, H)``."""
        return torch.cat([m.edge_states(*inputs) for m in self.each], 1)

    def word_states(self, words: torch.Tensor, lengths: torch.Tensor
                    ) -> tuple[torch.Tensor, ...]:
        """Every member's word states, member after member."""
        return tuple(t for m in self.each for t in m.word_states(words, lengths))

    def decoding_state(self, batch: Batch, words: Sequence[torch.Tensor],
                       encoded: torch.Tensor, keep: torch.Tensor | None) -> State:
        """Every member's decoding state; the members learned their route memory from the
        same data, so its look-up is made once."""
        n = len(self.members)
        per = len(words) // n
        states: list[State] = []
        for i, (m, enc) in enumerate(zip(self.each, encoded.chunk(n, dim=1), strict=True)):
            states.append(m.decoding_state(batch, words[i * per:(i + 1) * per], enc, keep,
                                           states[0].get("known") if states else None))
        return _merge(states)

    def encode_graph(self, batch: Batch) -> torch.Tensor:
        return self.edge_states(*self.edge_inputs(batch, self.keep_memory(batch)))

    def step(self, state: State, prev: torch.Tensor, allowed: torch.Tensor | None = None
             ) -> tuple[torch.Tensor, torch.Tensor, State]:
        """The mean of the members' log-probabilities, and of their graph attention."""
        logps, attentions, states = [], [], []
        for member, own in zip(self.each, _split(state, len(self.members)), strict=True):
            logits, attention, new = member.step(own, prev, allowed)
            logps.append(torch.log_softmax(logits, -1))
            attentions.append(attention)
            states.append(new)
        return (torch.stack(logps).mean(0), torch.stack(attentions).mean(0), _merge(states))

    @torch.no_grad()
    def decode(self, batch: Batch, *, beam_size: int = 1,
               graph_encoding: torch.Tensor | None = None) -> list[Decoded]:
        return plan_edges(self, self, batch, beam_size=beam_size, graph_encoding=graph_encoding)
