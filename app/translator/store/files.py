"""The torch-free half of the model store: find a model folder, verify it, read its files.

:func:`read_model_folder` checks that every file is present and that every
checksum matches, then parses the configuration, vocabularies and
preprocessing settings into a :class:`ModelFolder`; each failure raises
:class:`ModelStoreError` naming the file. Turning the weights into a network
is left to :func:`app.translator.store.folder.load_model` (torch). The layout is
described in :mod:`app.translator.store.folder`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.text.preprocess import PreprocessError, Preprocessor
from app.text.vocab import Vocab, VocabError
from app.translator.config import MAX_MEMBERS, ConfigError, ModelConfig, TrainConfig
from app.translator.errors import ModelStoreError
from app.translator.featurizer import Featurizer
from app.translator.landmark_goals import FILE as LANDMARKS_FILE
from app.translator.landmark_goals import LandmarkGoals

__all__ = ["CONTENT_FILES", "DEFAULT_POINTER", "FILES", "FORMAT", "MAX_MEMBERS", "ModelFolder",
           "OPTIONAL_FILES", "StoredModel", "WEIGHTS_DTYPES", "is_model_folder",
           "read_model_folder", "resolve_model_dir", "sha256"]

FORMAT = 1
CONTENT_FILES = ("config.json", "weights.pt", "vocab.json", "preprocess.json", "metrics.json",
                 "MODEL_CARD.md")
FILES = (*CONTENT_FILES, "SHA256SUMS")
OPTIONAL_FILES = (LANDMARKS_FILE,)  # checked like the rest where SHA256SUMS lists them
DEFAULT_POINTER = "default"
WEIGHTS_DTYPES = ("float16", "int8")  # how weights.pt stores them (app.translator.store.quantize)


@dataclass(frozen=True)
class StoredModel:
    """What a loaded model says of itself."""

    directory: Path
    name: str
    version: str  # the first 12 hex digits of the weights' SHA-256
    config: dict[str, Any]  # config.json as read
    model_config: ModelConfig
    train_config: TrainConfig
    metrics: dict[str, Any]
    members: int = 1  # more than 1: an ensemble (app.translator.models.ensemble), one weights file
    landmark_goals: LandmarkGoals | None = None  # app.translator.landmark_goals, if it has them


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def is_model_folder(path: str | Path) -> bool:
    """Whether ``path`` looks like a model folder (it has ``SHA256SUMS``); loading checks
    the rest."""
    return (Path(path) / "SHA256SUMS").is_file()


def resolve_model_dir(path: str | Path) -> Path:
    """A model folder itself, or the folder a pointer file (``model_store/default``) names."""
    p = Path(path)
    if p.is_dir():
        return p
    if p.is_file():
        name = p.read_text(encoding="utf-8").strip()
        target = p.parent / name
        if not name or not target.is_dir():
            raise ModelStoreError(f"{p} names {name!r}, which is not a folder in {p.parent}")
        return target
    raise ModelStoreError(f"model folder {p} does not exist")


def _read_checked(directory: Path) -> dict[str, bytes]:
    missing = [f for f in FILES if not (directory / f).is_file()]
    if missing:
        raise ModelStoreError(f"model folder {directory} lacks {', '.join(missing)}")
    sums: dict[str, str] = {}
    for lineno, line in enumerate((directory / "SHA256SUMS").read_text("utf-8").splitlines(), 1):
        parts = line.split()
        if len(parts) != 2 or len(parts[0]) != 64:
            raise ModelStoreError(f"{directory / 'SHA256SUMS'}:{lineno}: expected "
                                  f"'<sha256>  <file>', got {line[:80]!r}")
        sums[parts[1]] = parts[0]
    data: dict[str, bytes] = {}
    for fname in OPTIONAL_FILES:
        if (directory / fname).is_file() and fname not in sums:
            raise ModelStoreError(f"{directory / 'SHA256SUMS'} has no checksum for {fname}")
        if fname in sums and not (directory / fname).is_file():
            raise ModelStoreError(f"model folder {directory} lacks {fname}")
    for fname in (*CONTENT_FILES, *(f for f in OPTIONAL_FILES if f in sums)):
        if fname not in sums:
            raise ModelStoreError(f"{directory / 'SHA256SUMS'} has no checksum for {fname}")
        data[fname] = (directory / fname).read_bytes()
        if sha256(data[fname]) != sums[fname]:
            raise ModelStoreError(f"{directory / fname} is corrupted: its SHA-256 does not "
                                  "match SHA256SUMS")
    return data


def _json(directory: Path, fname: str, data: bytes) -> Any:
    try:
        return json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelStoreError(f"{directory / fname} is not valid JSON: {err}") from err


@dataclass(frozen=True)
class ModelFolder:
    """A verified model folder, parsed; ``weights`` is the raw ``weights.pt``."""

    stored: StoredModel
    featurizer: Featurizer
    weights: bytes


def read_model_folder(path: str | Path) -> ModelFolder:
    """Verify and parse a model folder (or the folder a pointer file names)."""
    directory = resolve_model_dir(path)
    data = _read_checked(directory)
    config = _json(directory, "config.json", data["config.json"])
    vocab = _json(directory, "vocab.json", data["vocab.json"])
    pre = _json(directory, "preprocess.json", data["preprocess.json"])
    metrics = _json(directory, "metrics.json", data["metrics.json"])
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise ModelStoreError(f"{directory / 'config.json'}: unknown format "
                              f"{config.get('format') if isinstance(config, dict) else config!r}"
                              f" (this code reads format {FORMAT})")
    try:
        mc = ModelConfig.from_dict(config["model"])
        tc = TrainConfig.from_dict(config["train"])
        fz_settings = config["featurizer"]
        featurizer = Featurizer(Preprocessor.from_dict(pre), Vocab.from_dict(vocab["words"]),
                                Vocab.from_dict(vocab["graph_tokens"]),
                                ordered=bool(fz_settings["ordered"]),
                                max_triplets=int(fz_settings["max_triplets"]))
    except (KeyError, TypeError) as err:
        raise ModelStoreError(f"{directory}: config.json or vocab.json lacks {err}") from err
    except (ConfigError, VocabError, PreprocessError) as err:
        raise ModelStoreError(f"{directory}: {err}") from err
    if featurizer.ordered != mc.ordered_triplets:
        raise ModelStoreError(f"{directory / 'config.json'}: featurizer order "
                              f"{featurizer.ordered} does not match the model's "
                              f"ordered_triplets={mc.ordered_triplets}")
    dtype = config.get("weights_dtype", "float16")
    if dtype not in WEIGHTS_DTYPES:
        raise ModelStoreError(f"{directory / 'config.json'}: weights_dtype must be one of "
                              f"{', '.join(WEIGHTS_DTYPES)}, got {dtype!r}")
    members = config.get("members", 1)
    if not isinstance(members, int) or isinstance(members, bool) or not 1 <= members <= MAX_MEMBERS:
        raise ModelStoreError(f"{directory / 'config.json'}: members must be an integer "
                              f"from 1 to {MAX_MEMBERS}, got {members!r}")
    if members > 1 and mc.decoder != "edge":
        raise ModelStoreError(f"{directory / 'config.json'}: an ensemble of {members} "
                              f"members needs edge-pointer members, not {mc.decoder!r} ones")
    goals = _landmark_goals(directory, data)
    # the version names what plans depend on: the weights, and the landmark goals if any
    version = sha256(data["weights.pt"] + data.get(LANDMARKS_FILE, b""))[:12]
    name = str(config.get("name") or directory.name)
    stored = StoredModel(directory, name, version, config, mc, tc,
                         metrics if isinstance(metrics, dict) else {}, members, goals)
    return ModelFolder(stored, featurizer, data["weights.pt"])


def _landmark_goals(directory: Path, data: dict[str, bytes]) -> LandmarkGoals | None:
    if LANDMARKS_FILE not in data:
        return None
    try:
        return LandmarkGoals.from_dict(_json(directory, LANDMARKS_FILE, data[LANDMARKS_FILE]))
    except ValueError as err:
        raise ModelStoreError(f"{directory / LANDMARKS_FILE}: {err}") from err
