"""An ensemble of edge pointers: several trained members that decode one plan together.

Members are runs of one row that differ only in their seed. So they share the
featurizer and the model configuration, and each has learned its own weights.
At every decoding step, each member scores the allowed tokens. The ensemble
takes the mean of the members' log-probabilities, a geometric mean of their
distributions that the search normalises again under the mask. Greedy and beam
search then run unchanged (:mod:`app.translator.decoding.search`).

An ensemble is stored as one model folder (:mod:`app.translator.store.folder`): the
members' weights in one state dict under ``members.<i>.``, and ``"members": n``
in ``config.json``. It is built from finished members, not trained:
:func:`ensemble_of` checks that they fit together.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import torch
from torch import nn

from app.translator.batch import Batch
from app.translator.config import ModelConfig, TrainConfig
from app.translator.decoding.search import Decoded, State
from app.translator.errors import ModelBuildError
from app.translator.featurizer import Featurizer
from app.translator.models.edge_pointer import EdgePointerModel, search_edges
from app.translator.store.files import MAX_MEMBERS, is_model_folder
from app.translator.store.folder import load_model
from app.translator.training.averaging import RECORD as AVERAGED_RECORD
from app.translator.training.averaging import load_averaged_run
from app.translator.training.train import load_run

__all__ = ["MAX_MEMBERS", "EnsembleModel", "Member", "ensemble_card", "ensemble_of",
           "load_member"]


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
    """Edge-pointer members that decode as one (built by :func:`ensemble_of` or the store)."""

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

    @property
    def each(self) -> list[EdgePointerModel]:
        return [cast(EdgePointerModel, m) for m in self.members]

    def forward(self, batch: Batch, **_: object) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError("an ensemble is not trained: train its members "
                                  "(navplan train or navplan table3), then join them "
                                  "with navplan ensemble")

    def encode_graph(self, batch: Batch) -> torch.Tensor:
        """The members' edge encodings side by side ``(B, L, n * H)``."""
        return torch.cat([m.encode_graph(batch) for m in self.each], -1)

    def step(self, state: State, prev: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, State]:
        """The mean of the members' log-probabilities, and of their graph attention."""
        logps, attentions, states = [], [], []
        for member, own in zip(self.each, _split(state, len(self.members)), strict=True):
            logits, attention, new = member.step(own, prev)
            logps.append(torch.log_softmax(logits, -1))
            attentions.append(attention)
            states.append(new)
        return (torch.stack(logps).mean(0), torch.stack(attentions).mean(0), _merge(states))

    @torch.no_grad()
    def decode(self, batch: Batch, *, beam_size: int = 1,
               graph_encoding: torch.Tensor | None = None) -> list[Decoded]:
        parts: Sequence[torch.Tensor | None] = (
            [None] * len(self.members) if graph_encoding is None
            else graph_encoding.chunk(len(self.members), dim=-1))
        state = _merge([m._start(batch, enc) for m, enc in zip(self.each, parts, strict=True)])
        return search_edges(self.step, state, batch, runs=self.config.cf_runs,
                            beam_size=beam_size, max_steps=self.config.max_decode_steps)


@dataclass(frozen=True)
class Member:
    """A trained member and where it came from."""

    model: nn.Module
    featurizer: Featurizer
    model_config: ModelConfig
    train_config: TrainConfig
    source: str  # the folder, as given
    weights: str  # "averaged", "best epoch" or "stored"


def load_member(folder: str | Path) -> Member:
    """A member from a model folder (``model_store/<name>``) or a finished run folder.

    A run folder gives its averaged weights where averaging kept them
    (:mod:`app.translator.training.averaging`), else its best epoch's.
    """
    path = Path(folder)
    if is_model_folder(path):
        model, featurizer, stored = load_model(path)
        if stored.members > 1:
            raise ModelBuildError(f"{path} is an ensemble already; give its members' folders")
        return Member(model, featurizer, stored.model_config, stored.train_config, str(folder),
                      "stored")
    averaged = (path / AVERAGED_RECORD).exists()
    run = load_averaged_run(path) if averaged else load_run(path)
    kept = averaged and json.loads((path / AVERAGED_RECORD).read_text("utf-8"))["kept"]
    return Member(run.model, run.featurizer, run.model_config, run.train_config, str(folder),
                  "averaged" if kept else "best epoch")


def ensemble_card(name: str, members: Sequence[Member], metrics: Mapping[str, Any],
                  command: str) -> str:
    """The model card of an ensemble folder; ``command`` is the one that built it."""
    lines = [f"# {name}", "",
             f"An ensemble of {len(members)} edge pointers: at "
             "each decoding step the plan takes the mean of the members' log-probabilities, "
             "under the same mask.", "", f"Built by `{command}`.", "", "Members:", ""]
    lines += [f"- `{m.source}`: seed {m.train_config.seed}, {m.weights} weights"
              for m in members]
    for split, scores in metrics.get("scores", {}).items():
        lines += ["", f"On {split}: " + ", ".join(f"{k} {v:.2f}" for k, v in scores.items())]
    lines += ["", "- Weights are stored in float16.", ""]
    return "\n".join(lines)


def ensemble_of(members: Sequence[Member]) -> EnsembleModel:
    """One ensemble of trained members that read their input alike."""
    if not members:
        raise ModelBuildError("an ensemble needs members")
    reference = members[0].featurizer.to_dict()
    for m in members[1:]:
        if m.featurizer.to_dict() != reference:
            raise ModelBuildError(f"{m.source} reads its input with another vocabulary or "
                                  f"preprocessing than {members[0].source}; ensemble members "
                                  "must be trained on the same data")
    if len({m.source for m in members}) < len(members):
        raise ModelBuildError("a member is named twice; each member must be its own run")
    return EnsembleModel([m.model.eval() for m in members])
