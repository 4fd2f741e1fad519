"""Weights stored as int8 rows: the bound on each weight's error, the folder's size and
config, repacking a folder in place, and a clear error for every broken piece."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch
from translator_fixture import featurized, resum, save_tiny, small
from typer.testing import CliRunner

from app.cli import app
from app.experiments.plan import Table3
from app.experiments.rows import group
from app.translator.batch import collate
from app.translator.errors import ModelStoreError
from app.translator.store.files import is_model_folder, resolve_model_dir
from app.translator.store.folder import load_model, repack_model, save_model
from app.translator.store.quantize import SCALE, pack, unpack


def test_int8_rows_are_within_half_a_step_of_their_row() -> None:
    torch.manual_seed(0)
    w = torch.randn(64, 96) * torch.linspace(0.01, 3.0, 64)[:, None]  # rows of many scales
    w[5] = 0.0
    state = {"w": w, "bias": torch.randn(96), "count": torch.arange(4)}
    stored = pack(state, "int8", min_elements=1)
    assert stored["w"].dtype == torch.int8 and stored["w" + SCALE].shape == (64,)
    assert stored["bias"].dtype == torch.float16  # vectors stay float16
    assert torch.equal(stored["count"], state["count"])  # integers as they were
    back = unpack(stored)
    step = w.abs().amax(dim=1) / 127
    assert torch.all((back["w"] - w).abs() <= step[:, None] / 2 + 1e-6)
    assert torch.equal(back["w"][5], torch.zeros(96))
    assert back["bias"].dtype == torch.float32 and set(back) == set(state)


def test_small_matrices_stay_float16() -> None:
    stored = pack({"m": torch.randn(4, 4)}, "int8")
    assert stored["m"].dtype == torch.float16 and "m" + SCALE not in stored


def test_broken_packs_are_named() -> None:
    stored = pack({"m": torch.randn(8, 8)}, "int8", min_elements=1)
    with pytest.raises(ValueError, match="'m' without a scale"):
        unpack({"m": stored["m"]})
    with pytest.raises(ValueError, match="scale 'm:scale' but no tensor"):
        unpack({"m" + SCALE: stored["m" + SCALE]})
    with pytest.raises(ValueError, match="float16, int8"):
        pack({"m": torch.randn(8, 8)}, "int4")


@pytest.fixture()
def edge_folder(tmp_path: Path) -> tuple[Path, torch.nn.Module, object]:
    tiny = save_tiny(tmp_path / "tiny", "edge-pointer-fine")  # its map memory: 8,192 rows
    model, fz, info = load_model(tiny)
    folder = save_model(tmp_path / "m", model, fz, info.model_config, info.train_config,
                        name="m", metrics={"dev": {"EM": 1.0}}, card="# m\n")
    shutil.rmtree(tiny.parent)
    return folder, model, collate(featurized(small("edge-pointer-fine"))[1])


def test_int8_folder_is_smaller_and_loads_close(
        edge_folder: tuple[Path, torch.nn.Module, object]) -> None:
    folder, model, _ = edge_folder
    model, fz, info = load_model(folder)
    small_folder = save_model(folder.parent / "q", model, fz, info.model_config,
                              info.train_config, name="q", weights_dtype="int8")
    assert json.loads((small_folder / "config.json").read_text())["weights_dtype"] == "int8"
    size = (small_folder / "weights.pt").stat().st_size
    # the tiny model's 16-wide rows: a byte a weight plus a 4-byte scale a row, against 2
    assert size / (folder / "weights.pt").stat().st_size < 0.75
    loaded, _, _ = load_model(small_folder)
    for name, want in model.state_dict().items():
        got = loaded.state_dict()[name]
        if want.is_floating_point():
            tol = want.abs().max().item() / 127 if want.dim() >= 2 else 1e-3 * (
                1 + want.abs().max().item())
            assert (got - want).abs().max().item() <= tol, name
        else:
            assert torch.equal(got, want), name


def test_repack_in_place_keeps_the_network_and_records_its_source(
        edge_folder: tuple[Path, torch.nn.Module, object]) -> None:
    folder, _, batch = edge_folder
    before, _, first = load_model(folder)
    repack_model(folder, folder, "int8")
    after, _, second = load_model(folder)
    assert second.version != first.version and second.config["weights_dtype"] == "int8"
    assert {k: v for k, v in second.metrics.items() if k != "repacked"} == first.metrics
    assert second.metrics["repacked"] == {"from_version": first.version,
                                          "weights_dtype": "int8"}
    assert second.model_config == first.model_config and second.name == first.name
    assert [d.behaviors for d in after.decode(batch)] == [d.behaviors for d in
                                                          before.decode(batch)]
    repack_model(folder, folder, "int8")  # again: the first source stays recorded
    assert load_model(folder)[2].metrics["repacked"]["from_version"] == first.version
    assert [p.name for p in folder.parent.iterdir()] == [folder.name]  # no scratch left


def test_model_card_says_how_the_weights_are_stored(
        edge_folder: tuple[Path, torch.nn.Module, object]) -> None:
    folder = edge_folder[0]
    assert (folder / "MODEL_CARD.md").read_text().endswith(
        "\n\n- Weights are stored in float16.\n")
    repack_model(folder, folder, "int8")
    card = (folder / "MODEL_CARD.md").read_text()
    assert card.count("- Weights are stored in") == 1 and "stored in int8" in card
    assert card.startswith("# m\n")


def test_failed_repack_leaves_the_folder_as_it_was(
        edge_folder: tuple[Path, torch.nn.Module, object]) -> None:
    folder = edge_folder[0]
    version = load_model(folder)[2].version
    with pytest.raises(ValueError, match="weights dtype"):
        repack_model(folder, folder, "int4")
    assert load_model(folder)[2].version == version


def test_repack_never_replaces_what_is_not_a_model_folder(
        edge_folder: tuple[Path, torch.nn.Module, object], tmp_path: Path) -> None:
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    with pytest.raises(ModelStoreError, match="notes exists and is not a model folder"):
        repack_model(edge_folder[0], other, "int8")
    assert [p.name for p in other.iterdir()] == ["keep.txt"]
    assert not (tmp_path / "notes.repacking").exists()


def test_unknown_weights_dtype_in_config_is_reported(
        edge_folder: tuple[Path, torch.nn.Module, object]) -> None:
    folder = edge_folder[0]
    doc = json.loads((folder / "config.json").read_text())
    doc["weights_dtype"] = "int3"
    (folder / "config.json").write_text(json.dumps(doc))
    resum(folder)
    with pytest.raises(ModelStoreError, match="config.json: weights_dtype must be one of "
                                              "float16, int8, got 'int3'"):
        load_model(folder)


def test_repack_command(edge_folder: tuple[Path, torch.nn.Module, object], tmp_path: Path
                        ) -> None:
    folder = edge_folder[0]
    runner = CliRunner()
    out = tmp_path / "packed"
    result = runner.invoke(app, ["repack", "--model", str(folder), "--weights", "int8",
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out} (int8 weights" in result.output
    assert load_model(out)[2].config["weights_dtype"] == "int8"
    assert load_model(folder)[2].config["weights_dtype"] == "float16"  # source untouched
    bad = runner.invoke(app, ["repack", "--model", str(folder), "--weights", "int4"])
    assert bad.exit_code == 2 and "--weights must be one of float16, int8" in bad.output
    missing = runner.invoke(app, ["repack", "--model", str(tmp_path / "nope"),
                                  "--weights", "int8"])
    assert missing.exit_code == 1 and "does not exist" in missing.output


def test_committed_fine_map_models_are_within_their_sizes() -> None:
    """Every fine-map Table 3 row's committed model within 3 MB, where ``make table3-fine``
    puts it; the default within 20 MB."""
    root = Path(__file__).resolve().parents[1]
    plan = Table3(root / "data", maps_dir=root / "maps-fine",
                  store_dir=root / "model_store" / "table3-fine", rows=group("fine"))

    def size(folder: Path) -> int:
        return sum(f.stat().st_size for f in folder.iterdir())

    folders = [plan.model_dir(name) for name in plan.rows
               if is_model_folder(plan.model_dir(name))]
    assert len(folders) >= 9  # the paper's seven and navplan's rows for fine maps
    assert {f.name: size(f) for f in folders if size(f) > 3_000_000} == {}
    assert size(resolve_model_dir(root / "model_store" / "default")) <= 20_000_000
