"""Ensemble members: trained runs or model folders, checked to fit together and joined.

An ensemble (:class:`app.translator.models.ensemble.EnsembleModel`) is built from
finished members, not trained: :func:`ensemble_of` checks that they read their
input alike; :func:`ensemble_card` describes the result.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from torch import nn

from app.translator.config import ModelConfig, TrainConfig
from app.translator.errors import ModelBuildError
from app.translator.featurizer import Featurizer
from app.translator.models.ensemble import EnsembleModel
from app.translator.store.files import is_model_folder
from app.translator.store.folder import load_model
from app.translator.training.averaging import RECORD as AVERAGED_RECORD
from app.translator.training.averaging import load_averaged_run
from app.translator.training.train import load_run

__all__ = ["Member", "ensemble_card", "ensemble_of", "load_member"]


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
    lines += [""]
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
    ensemble = EnsembleModel([m.model.eval() for m in members])
    ensemble.check_shared_memory()
    return ensemble
