"""A trained translator as a folder ``model_store/<name>/``, verified on load.

Files:

- ``config.json``: format version, name, the model and training configs and the
  featurizer settings (triplet order and limit);
- ``weights.pt``: ``torch.save`` of the state dict in float16 (loaded as float32);
- ``vocab.json``: the word and graph-token vocabularies;
- ``preprocess.json``: the preprocessing settings, protected words and corrections;
- ``metrics.json``: evaluation figures (free-form, for the model card and ``/models``);
- ``MODEL_CARD.md``: a short human description;
- ``SHA256SUMS``: ``<sha256>  <file>`` for every file above.

:func:`load_model` checks that every file is present, that every checksum
matches, and that the weights fit the configuration and the vocabularies; each
failure raises :class:`ModelStoreError` naming the file. ``model_store/default``
is a text file holding the folder name of the model the service loads.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from app.text.preprocess import PreprocessError, Preprocessor
from app.text.vocab import Vocab, VocabError
from app.translator.config import ConfigError, ModelConfig, TrainConfig
from app.translator.errors import ModelBuildError, ModelStoreError
from app.translator.featurizer import Featurizer
from app.translator.interface import build_model

__all__ = ["FILES", "FORMAT", "StoredModel", "load_model", "resolve_model_dir", "save_model"]

FORMAT = 1
CONTENT_FILES = ("config.json", "weights.pt", "vocab.json", "preprocess.json", "metrics.json",
                 "MODEL_CARD.md")
FILES = (*CONTENT_FILES, "SHA256SUMS")
DEFAULT_POINTER = "default"


@dataclass(frozen=True)
class StoredModel:
    directory: Path
    name: str
    version: str  # the first 12 hex digits of the weights' SHA-256
    config: dict[str, Any]  # config.json as read
    model_config: ModelConfig
    train_config: TrainConfig
    metrics: dict[str, Any]


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _dump(doc: Any) -> bytes:
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode("utf-8")


def save_model(directory: str | Path, model: torch.nn.Module, featurizer: Featurizer,
               model_config: ModelConfig, train_config: TrainConfig, *, name: str,
               metrics: Mapping[str, Any] | None = None, card: str = "") -> Path:
    """Write the folder (replacing its files) and return it."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    half = {k: (v.half() if v.is_floating_point() else v)
            for k, v in model.state_dict().items()}
    buf = io.BytesIO()
    torch.save(half, buf)
    fz = featurizer.to_dict()
    contents = {
        "config.json": _dump({"format": FORMAT, "name": name, "model": model_config.to_dict(),
                              "train": train_config.to_dict(),
                              "featurizer": {"ordered": fz["ordered"],
                                             "max_triplets": fz["max_triplets"]},
                              "weights_dtype": "float16"}),
        "weights.pt": buf.getvalue(),
        "vocab.json": _dump({"words": fz["words"], "graph_tokens": fz["graph_tokens"]}),
        "preprocess.json": _dump(fz["preprocess"]),
        "metrics.json": _dump(dict(metrics or {})),
        "MODEL_CARD.md": (card or f"# {name}\n").encode("utf-8"),
    }
    for fname, data in contents.items():
        (out / fname).write_bytes(data)
    sums = "".join(f"{_sha256(data)}  {fname}\n" for fname, data in contents.items())
    (out / "SHA256SUMS").write_text(sums, encoding="utf-8")
    return out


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
    for fname in CONTENT_FILES:
        if fname not in sums:
            raise ModelStoreError(f"{directory / 'SHA256SUMS'} has no checksum for {fname}")
        data[fname] = (directory / fname).read_bytes()
        if _sha256(data[fname]) != sums[fname]:
            raise ModelStoreError(f"{directory / fname} is corrupted: its SHA-256 does not "
                                  "match SHA256SUMS")
    return data


def _json(directory: Path, fname: str, data: bytes) -> Any:
    try:
        return json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelStoreError(f"{directory / fname} is not valid JSON: {err}") from err


def load_model(path: str | Path) -> tuple[torch.nn.Module, Featurizer, StoredModel]:
    """Verify and load a model folder (or the folder a pointer file names)."""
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
    try:
        model = build_model(mc, featurizer)
        state = torch.load(io.BytesIO(data["weights.pt"]), weights_only=True)
        model.load_state_dict({k: v.float() if v.is_floating_point() else v
                               for k, v in state.items()})
    except ModelBuildError as err:
        raise ModelStoreError(f"{directory}: {err}") from err
    except (RuntimeError, AttributeError, EOFError, ValueError) as err:
        detail = " ".join(str(err).split())[:300] or type(err).__name__
        raise ModelStoreError(f"{directory / 'weights.pt'} does not match config.json and "
                              f"vocab.json: {detail}") from err
    model.eval()
    version = _sha256(data["weights.pt"])[:12]
    name = str(config.get("name") or directory.name)
    return model, featurizer, StoredModel(directory, name, version, config, mc, tc,
                                          metrics if isinstance(metrics, dict) else {})
