"""The model store: round trip, size, and a clear ModelStoreError for every corruption."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from translator_fixture import featurized, resum, small

from app.translator.batch import collate
from app.translator.config import TrainConfig
from app.translator.errors import ModelStoreError
from app.translator.models.interface import build_model
from app.translator.store.folder import FILES, load_model, resolve_model_dir, save_model


@pytest.fixture()
def stored(tmp_path: Path) -> tuple[Path, torch.nn.Module, object]:
    config = small("ours-mask-ordered")
    fz, items = featurized(config)
    torch.manual_seed(0)
    model = build_model(config, fz).eval()
    folder = save_model(tmp_path / "m", model, fz, config, TrainConfig(), name="m",
                        metrics={"dev": {"EM": 1.0}}, card="# m\n")
    return folder, model, collate(items)


def test_round_trip_plans_the_same(stored: tuple[Path, torch.nn.Module, object]) -> None:
    folder, model, batch = stored
    assert sorted(p.name for p in folder.iterdir()) == sorted(FILES)
    loaded, fz, info = load_model(folder)
    assert info.name == "m" and len(info.version) == 12 and info.metrics["dev"]["EM"] == 1.0
    a = [d.behaviors for d in model.decode(batch)]
    b = [d.behaviors for d in loaded.decode(batch)]
    assert a == b
    weights = torch.load(folder / "weights.pt", weights_only=True)
    assert all(v.dtype == torch.float16 for v in weights.values() if v.is_floating_point())


def test_pointer_file_names_the_default(stored: tuple[Path, torch.nn.Module, object]) -> None:
    folder = stored[0]
    (folder.parent / "default").write_text("m\n")
    assert resolve_model_dir(folder.parent / "default") == folder
    (folder.parent / "default").write_text("nothing-here\n")
    with pytest.raises(ModelStoreError, match="nothing-here"):
        resolve_model_dir(folder.parent / "default")


@pytest.mark.parametrize("name", FILES)
def test_missing_file_is_named(stored: tuple[Path, torch.nn.Module, object], name: str) -> None:
    folder = stored[0]
    (folder / name).unlink()
    with pytest.raises(ModelStoreError, match=f"lacks {name}"):
        load_model(folder)


@pytest.mark.parametrize("name", ["weights.pt", "vocab.json", "config.json", "MODEL_CARD.md"])
def test_changed_file_fails_its_checksum(stored: tuple[Path, torch.nn.Module, object],
                                        name: str) -> None:
    folder = stored[0]
    data = bytearray((folder / name).read_bytes())
    data[len(data) // 2] ^= 0xFF
    (folder / name).write_bytes(bytes(data))
    with pytest.raises(ModelStoreError, match=f"{name} is corrupted"):
        load_model(folder)


def test_mismatched_config_is_reported(stored: tuple[Path, torch.nn.Module, object]) -> None:
    folder = stored[0]
    doc = json.loads((folder / "config.json").read_text())
    doc["model"]["hidden"] = 24  # the weights were trained with 16
    (folder / "config.json").write_text(json.dumps(doc))
    resum(folder)  # checksums are right, the content does not fit
    with pytest.raises(ModelStoreError, match="weights.pt does not match config.json"):
        load_model(folder)


def test_mismatched_vocabulary_is_reported(stored: tuple[Path, torch.nn.Module, object]) -> None:
    folder = stored[0]
    doc = json.loads((folder / "vocab.json").read_text())
    doc["words"]["tokens"].append("zzz-extra")
    (folder / "vocab.json").write_text(json.dumps(doc))
    resum(folder)
    with pytest.raises(ModelStoreError, match="does not match"):
        load_model(folder)


def test_bad_config_field_is_reported(stored: tuple[Path, torch.nn.Module, object]) -> None:
    folder = stored[0]
    doc = json.loads((folder / "config.json").read_text())
    doc["model"]["hiden"] = 3
    (folder / "config.json").write_text(json.dumps(doc))
    resum(folder)
    with pytest.raises(ModelStoreError, match="hiden"):
        load_model(folder)
