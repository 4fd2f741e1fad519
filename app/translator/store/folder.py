"""A trained translator as a folder ``model_store/<name>/``, verified on load.

Files:

- ``config.json``: format version, name, the model and training configs and the
  featurizer settings (triplet order and limit); ``members``, when more than 1,
  makes the folder an ensemble (:mod:`app.translator.models.ensemble`) whose members'
  weights sit under ``members.<i>.`` in the one state dict;
- ``weights.pt``: ``torch.save`` of the state dict in float16, or with its large matrices
  as int8 rows (``weights_dtype`` in ``config.json``; :mod:`app.translator.store.quantize`),
  loaded as float32;
- ``vocab.json``: the word and graph-token vocabularies;
- ``preprocess.json``: the preprocessing settings, protected words and corrections;
- ``metrics.json``: evaluation figures (free-form, for the model card and ``/models``);
- ``MODEL_CARD.md``: a short human description;
- ``landmark_goals.json``, optional: the goals training instructions ended at by the
  landmark words of their last sentence, per map (:mod:`app.translator.landmark_goals`);
- ``SHA256SUMS``: ``<sha256>  <file>`` for every file above.

:func:`load_model` checks that every file is present, that every checksum
matches (:mod:`app.translator.store.files`, which needs no torch), and that the
weights fit the configuration and the vocabularies; each failure raises
:class:`ModelStoreError` naming the file. ``model_store/default``
is a text file holding the folder name of the model the service loads.
"""

from __future__ import annotations

import io
import json
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from app.translator.config import ModelConfig, TrainConfig
from app.translator.errors import ModelBuildError, ModelStoreError
from app.translator.featurizer import Featurizer
from app.translator.landmark_goals import FILE as LANDMARKS_FILE
from app.translator.landmark_goals import LandmarkGoals
from app.translator.models.ensemble import EnsembleModel
from app.translator.models.interface import build_model
from app.translator.store.files import (
    CONTENT_FILES,
    DEFAULT_POINTER,
    FILES,
    FORMAT,
    StoredModel,
    is_model_folder,
    read_model_folder,
    resolve_model_dir,
    sha256,
)
from app.translator.store.quantize import MIN_ELEMENTS, pack, unpack

__all__ = ["CONTENT_FILES", "DEFAULT_POINTER", "FILES", "FORMAT", "StoredModel", "load_model",
           "repack_model", "resolve_model_dir", "save_model"]


def _dump(doc: Any) -> bytes:
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode("utf-8")


WEIGHTS_NOTE = "- Weights are stored in "
_NOTES = {"float16": "float16.",
          "int8": f"int8, a float32 scale per row, for every matrix of {MIN_ELEMENTS:,} weights "
                  "or more; the rest in float16."}


GOALS_NOTE = "- Landmark goals: "


def card_with_notes(card: str, weights_dtype: str, goals: LandmarkGoals | None = None) -> str:
    """``card`` with its lines on how the weights are stored (:data:`WEIGHTS_NOTE`) and on
    its landmark goals (:data:`GOALS_NOTE`) replaced by, or ended with, those of
    ``weights_dtype`` and ``goals`` (none without them)."""
    lines = [line for line in card.rstrip("\n").split("\n")
             if not line.startswith((WEIGHTS_NOTE, GOALS_NOTE))]
    while lines and not lines[-1].strip():
        lines.pop()
    notes = [WEIGHTS_NOTE + _NOTES[weights_dtype]]
    if goals is not None:
        notes.append(f"{GOALS_NOTE}{len(goals.counts)} maps, {goals.pairs} (map, word) pairs in "
                     f"{LANDMARKS_FILE}, weight {goals.weight:g}, smoothing "
                     f"{goals.smoothing:g} (app/translator/landmark_goals.py).")
    return "\n".join([*lines, "", *notes, ""])


def save_model(directory: str | Path, model: torch.nn.Module, featurizer: Featurizer,
               model_config: ModelConfig, train_config: TrainConfig, *, name: str,
               metrics: Mapping[str, Any] | None = None, card: str = "",
               weights_dtype: str = "float16", landmark_goals: LandmarkGoals | None = None
               ) -> Path:
    """Write the folder (replacing its files) and return it; ``weights_dtype`` is one of
    :data:`app.translator.store.quantize.DTYPES`, and the model card ends with a line
    saying so; ``landmark_goals`` are written beside the weights when given."""
    stored = pack(model.state_dict(), weights_dtype)
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    torch.save(stored, buf)
    fz = featurizer.to_dict()
    members = len(getattr(model, "members", ())) or 1
    contents = {
        "config.json": _dump({"format": FORMAT, "name": name, "model": model_config.to_dict(),
                              "train": train_config.to_dict(),
                              "featurizer": {"ordered": fz["ordered"],
                                             "max_triplets": fz["max_triplets"]},
                              "weights_dtype": weights_dtype,
                              **({"members": members} if members > 1 else {})}),
        "weights.pt": buf.getvalue(),
        "vocab.json": _dump({"words": fz["words"], "graph_tokens": fz["graph_tokens"]}),
        "preprocess.json": _dump(fz["preprocess"]),
        "metrics.json": _dump(dict(metrics or {})),
        "MODEL_CARD.md": card_with_notes(card or f"# {name}\n", weights_dtype,
                                         landmark_goals).encode("utf-8"),
    }
    (out / LANDMARKS_FILE).unlink(missing_ok=True)
    if landmark_goals is not None:
        contents[LANDMARKS_FILE] = _dump(landmark_goals.to_dict())
    for fname, data in contents.items():
        (out / fname).write_bytes(data)
    sums = "".join(f"{sha256(data)}  {fname}\n" for fname, data in contents.items())
    (out / "SHA256SUMS").write_text(sums, encoding="utf-8")
    return out


def load_model(path: str | Path) -> tuple[torch.nn.Module, Featurizer, StoredModel]:
    """Verify and load a model folder (or the folder a pointer file names)."""
    folder = read_model_folder(path)
    stored, featurizer = folder.stored, folder.featurizer
    directory = stored.directory
    try:
        model = build_model(stored.model_config, featurizer)
        if stored.members > 1:
            model = EnsembleModel([model, *(build_model(stored.model_config, featurizer)
                                            for _ in range(stored.members - 1))])
        state = torch.load(io.BytesIO(folder.weights), weights_only=True)
        model.load_state_dict(unpack(state))
        if isinstance(model, EnsembleModel):
            model.check_shared_memory()
    except ModelBuildError as err:
        raise ModelStoreError(f"{directory}: {err}") from err
    except (RuntimeError, AttributeError, EOFError, ValueError) as err:
        detail = " ".join(str(err).split())[:300] or type(err).__name__
        raise ModelStoreError(f"{directory / 'weights.pt'} does not match config.json and "
                              f"vocab.json: {detail}") from err
    model.eval()
    return model, featurizer, stored


KEEP = "keep"  # repack_model: the source's landmark goals, as they are


def repack_model(source: str | Path, out: str | Path, weights_dtype: str | None = None, *,
                 landmark_goals: LandmarkGoals | None | str = KEEP,
                 learned: Mapping[str, Any] | None = None) -> Path:
    """Store the model folder ``source`` again at ``out`` (which may be ``source`` itself):
    the same network, vocabularies and settings, with ``weights_dtype`` weights (default:
    as they are) and ``landmark_goals`` (default :data:`KEEP`; None drops them).
    ``metrics.json`` keeps the source's figures and records the weights version they
    were measured on: under ``repacked`` for new weights, under ``landmark_goals`` (with
    ``learned``, what the goals were learned from) for new goals. The folder is written
    beside ``out`` and then swapped in, so a failure leaves ``out`` as it was; an ``out``
    that exists but is not a model folder is an error."""
    target = Path(out)
    if target.exists() and not is_model_folder(target):
        raise ModelStoreError(f"{target} exists and is not a model folder: it is not replaced")
    model, featurizer, stored = load_model(source)
    scratch = target.with_name(target.name + ".repacking")
    old = target.with_name(target.name + ".replaced")
    for leftover in (scratch, old):
        shutil.rmtree(leftover, ignore_errors=True)
    metrics = dict(stored.metrics)
    dtype = weights_dtype or str(stored.config.get("weights_dtype", "float16"))
    if weights_dtype is not None:
        before = stored.metrics.get("repacked")
        first = before.get("from_version") if isinstance(before, dict) else None
        metrics["repacked"] = {"from_version": first or stored.version,
                               "weights_dtype": weights_dtype}
    goals = stored.landmark_goals if landmark_goals == KEEP else landmark_goals
    if landmark_goals is None:
        metrics.pop("landmark_goals", None)
    if isinstance(goals, LandmarkGoals) and landmark_goals != KEEP:
        before = stored.metrics.get("landmark_goals")
        first = before.get("figures_measured_on") if isinstance(before, dict) else None
        metrics["landmark_goals"] = {**(learned or {}),
                                     "figures_measured_on": first or stored.version}
    save_model(scratch, model, featurizer, stored.model_config, stored.train_config,
               name=stored.name, metrics=metrics,
               card=(stored.directory / "MODEL_CARD.md").read_text(encoding="utf-8"),
               weights_dtype=dtype,
               landmark_goals=goals if isinstance(goals, LandmarkGoals) else None)
    load_model(scratch)  # what was written loads, before anything is replaced
    if target.exists():
        target.rename(old)
    scratch.rename(target)
    shutil.rmtree(old, ignore_errors=True)
    return target
