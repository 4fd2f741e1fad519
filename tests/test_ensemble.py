"""Ensembles of edge pointers: one folder, both engines, the mean of the members' steps."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from test_translator_config import _two_map_data
from translator_fixture import (
    fixture_data,
    fixture_map,
    same_plans,
    save_tiny,
    tiny_model,
    tiny_table3,
    write_fixture_dataset,
)
from typer.testing import CliRunner

from app.cli import app as cli
from app.data.dataset import load_split
from app.experiments import rows, table3
from app.experiments.table3 import run_table3
from app.translator.api import Translator
from app.translator.config import TrainConfig
from app.translator.errors import ModelBuildError, ModelStoreError
from app.translator.evaluate import evaluate_items
from app.translator.featurizer import Featurizer
from app.translator.models.ensemble import EnsembleModel
from app.translator.store.files import CONTENT_FILES, sha256
from app.translator.store.folder import load_model, save_model
from app.translator.training.members import ensemble_of, load_member

ROW = "edge-pointer-routes"  # cf runs and the route memory: every part of the step


def _save_ensemble(tmp_path: Path, members: list[torch.nn.Module], fz: Featurizer,
                   name: str = "ensemble") -> Path:
    model = EnsembleModel(members)
    return save_model(tmp_path / name, model, fz, model.config, TrainConfig(), name=name)


def _rewrite(folder: Path, fname: str, data: bytes) -> None:
    """Replace one file of a model folder and its checksum (a folder still well formed)."""
    (folder / fname).write_bytes(data)
    sums = "".join(f"{sha256((folder / f).read_bytes())}  {f}\n" for f in CONTENT_FILES)
    (folder / "SHA256SUMS").write_text(sums, encoding="utf-8")


def test_an_ensemble_of_one_model_twice_plans_as_that_model(tmp_path: Path) -> None:
    model, fz, config = tiny_model(ROW)
    single = save_model(tmp_path / "single", model, fz, config, TrainConfig(), name="single")
    twice = _save_ensemble(tmp_path, [model, tiny_model(ROW)[0]], fz)  # the same weights
    examples, maps = fixture_data()
    for compiled in (False, True):
        one, two = (Translator.load(single, compiled=compiled),
                    Translator.load(twice, compiled=compiled))
        for ex in examples:
            for beam in (1, 3):
                same_plans(two.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam),
                           one.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam))


def test_members_of_different_seeds_plan_alike_eager_and_compiled(tmp_path: Path) -> None:
    members = [tiny_model(ROW, seed=s)[0] for s in (0, 1, 2)]
    fz = tiny_model(ROW)[1]
    folder = _save_ensemble(tmp_path, members, fz)
    lite, ref = Translator.load(folder, compiled=True), Translator.load(folder)
    assert lite.stored.members == ref.stored.members == 3
    examples, maps = fixture_data()
    for ex in examples:
        for beam in (1, 3):
            same_plans(lite.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam),
                       ref.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam))


def test_each_step_takes_the_mean_of_the_members_log_probabilities(tmp_path: Path) -> None:
    members = [tiny_model(ROW, seed=s)[0].eval() for s in (0, 1)]
    fz = tiny_model(ROW)[1]
    ensemble = EnsembleModel(members)
    examples, maps = fixture_data()
    batch = fz.batch([(maps[ex.map_id], ex.start, ex.instruction) for ex in examples])
    prev = torch.zeros(batch.size, dtype=torch.long)
    with torch.no_grad():
        states = [m.initial_state(batch) for m in members]
        merged = {f"{i}:{k}": v for i, s in enumerate(states) for k, v in s.items()}
        logits, _, _ = ensemble.step(merged, prev)
        own = [torch.log_softmax(m.step(s, prev)[0], -1) for m, s in zip(members, states,
                                                                          strict=True)]
    torch.testing.assert_close(logits, (own[0] + own[1]) / 2)
    assert not torch.allclose(own[0], own[1])  # the members do differ


def test_the_folder_holds_one_weights_file_under_member_prefixes(tmp_path: Path) -> None:
    members = [tiny_model(ROW, seed=s)[0] for s in (0, 1)]
    folder = _save_ensemble(tmp_path, members, tiny_model(ROW)[1])
    assert json.loads((folder / "config.json").read_text())["members"] == 2
    state = torch.load(folder / "weights.pt", weights_only=True)
    assert {k.split(".")[1] for k in state} == {"0", "1"}
    model, _, stored = load_model(folder)
    assert isinstance(model, EnsembleModel) and stored.members == 2


@pytest.mark.parametrize("members", [0, 9, "2", True, 1.5])
def test_a_bad_member_count_is_named(tmp_path: Path, members: object) -> None:
    folder = _save_ensemble(tmp_path, [tiny_model(ROW, seed=s)[0] for s in (0, 1)],
                            tiny_model(ROW)[1])
    config = json.loads((folder / "config.json").read_text())
    config["members"] = members
    _rewrite(folder, "config.json", json.dumps(config).encode())
    with pytest.raises(ModelStoreError, match="members must be an integer from 1 to 8"):
        Translator.load(folder)


def test_weights_for_fewer_members_than_config_names_are_refused(tmp_path: Path) -> None:
    folder = _save_ensemble(tmp_path, [tiny_model(ROW, seed=s)[0] for s in (0, 1)],
                            tiny_model(ROW)[1])
    config = json.loads((folder / "config.json").read_text())
    config["members"] = 3
    _rewrite(folder, "config.json", json.dumps(config).encode())
    with pytest.raises(ModelStoreError, match=r"weights.pt does not match .*config.json"):
        Translator.load(folder)


def test_members_with_different_route_memories_are_refused(tmp_path: Path) -> None:
    learned, fz, _ = tiny_model(ROW)
    empty = tiny_model(ROW)[0]
    empty.route_keys.fill_(-1)
    folder = _save_ensemble(tmp_path, [learned, empty], fz)
    with pytest.raises(ModelStoreError, match="route_keys differ"):
        Translator.load(folder)


def test_members_that_met_the_maps_in_another_order_share_one_map_memory(
        tmp_path: Path) -> None:
    a, fz, _ = tiny_model(ROW)
    b = tiny_model(ROW)[0]
    a._remember(torch.tensor([11, 12]))
    b.seen_maps.fill_(-1)
    b._remember(torch.tensor([12, 11, int(a.seen_maps[0])]))
    c = tiny_model(ROW)[0]
    loaded = Translator.load(_save_ensemble(tmp_path, [a, b], fz))
    batch = fz.batch([(fixture_map(), "O-1", "exit left")])
    assert loaded.model.keep_memory(batch).all()  # the fixture map is known to both
    c.seen_maps.fill_(-1)
    with pytest.raises(ModelStoreError, match="seen_maps differ"):
        Translator.load(_save_ensemble(tmp_path, [a, c], fz))


def test_members_that_read_input_differently_are_refused(tmp_path: Path) -> None:
    a = load_member(save_tiny(tmp_path, ROW))
    b = load_member(save_tiny(tmp_path, ROW, seed=1))
    other = Featurizer.from_dict({**b.featurizer.to_dict(), "max_triplets": 7})
    with pytest.raises(ModelBuildError, match="another vocabulary or preprocessing"):
        ensemble_of([a, type(b)(b.model, other, b.model_config, b.train_config, "x", "stored")])
    with pytest.raises(ModelBuildError, match="named twice"):
        ensemble_of([a, a])


def test_an_ensemble_needs_edge_pointers_of_one_config() -> None:
    with pytest.raises(ModelBuildError, match="edge-pointer models only"):
        EnsembleModel([tiny_model("ours-mask")[0], tiny_model("ours-mask", seed=1)[0]])
    with pytest.raises(ModelBuildError, match="share one model config"):
        EnsembleModel([tiny_model(ROW)[0], tiny_model("edge-pointer")[0]])
    with pytest.raises(ModelBuildError, match="2 to 8 members"):
        EnsembleModel([tiny_model(ROW)[0]])
    with pytest.raises(NotImplementedError, match="not trained"):
        EnsembleModel([tiny_model(ROW)[0], tiny_model(ROW, seed=1)[0]])(None)


def test_ensemble_command_joins_members_scores_them_and_saves_a_folder(tmp_path: Path) -> None:
    data = write_fixture_dataset(tmp_path / "data")
    members = [save_tiny(tmp_path, ROW, seed=s) for s in (0, 1)]
    out = tmp_path / "joined"
    result = CliRunner().invoke(cli, ["ensemble", *map(str, members), "--out", str(out),
                                      "--data", str(data), "--split", "dev"])
    assert result.exit_code == 0, result.output
    assert "dev: EM" in result.output and "2 members" in result.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert [m["seed"] for m in metrics["members"]] == [0, 1]
    assert set(metrics["scores"]["dev"]) == {"EM", "F1", "ED", "GM"}
    assert "seed 1, stored weights" in (out / "MODEL_CARD.md").read_text()
    navmap = fixture_map()
    same_plans(Translator.load(out, compiled=True).plan(navmap, "O-1", "exit left"),
               Translator.load(out).plan(navmap, "O-1", "exit left"))


def test_ensemble_command_needs_two_members_and_refuses_an_ensemble(tmp_path: Path) -> None:
    one = save_tiny(tmp_path, ROW)
    result = CliRunner().invoke(cli, ["ensemble", str(one), "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "at least two member folders" in result.output
    joined = _save_ensemble(tmp_path, [tiny_model(ROW, seed=s)[0] for s in (0, 1)],
                            tiny_model(ROW)[1])
    result = CliRunner().invoke(cli, ["ensemble", str(joined), str(one), "--out",
                                      str(tmp_path / "y")])
    assert result.exit_code == 1 and "is an ensemble already" in result.output
    assert not (tmp_path / "y").exists()


def test_the_ensemble_row_joins_three_seeds_and_reports_one_model(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(table3, "row",  # learned vectors: the word-piece table is an extra
                        lambda name: replace(rows.row(name), embeddings=None))
    data = _two_map_data(tmp_path / "data")
    names = ("edge-pointer-wordpiece", "edge-pointer-averaged", "edge-pointer-ensemble")
    plan = tiny_table3(tmp_path, data, names, max_epochs=2)
    lines: list[str] = []
    text = run_table3(plan, log=lines.append).read_text()
    runs = plan.runs_dir / "table3"
    for kind in ("full", "heldout"):
        for seed in (1, 2):  # trained for the ensemble, though the plan names seed 0 only
            assert (runs / "edge-pointer-averaged" / f"s{seed}" / kind / "eval.json").exists()
        doc = json.loads((runs / "edge-pointer-ensemble" / "s0" / kind / "eval.json").read_text())
        assert doc["members"]["seeds"] == [0, 1, 2] and len(doc["members"]["runs"]) == 3
        assert set(doc["splits"]) == ({"dev"} if kind == "full" else {"dev", "heldout"})
    model, fz, stored = load_model(plan.store_dir.parent / "edge-pointer-ensemble")
    assert stored.members == 3
    examples, maps = load_split(data, "dev")
    scores, _ = evaluate_items(model, fz.items(examples, maps))
    full = json.loads((runs / "edge-pointer-ensemble" / "s0" / "full" / "eval.json").read_text())
    assert abs(scores.em - full["splits"]["dev"]["em"]) < 1e-9  # float16 on disk, same plans
    assert "`edge-pointer-ensemble` is one model, not a mean over seeds" in text
    assert "| `edge-pointer-ensemble` |" in text.split("## Summary")[1]
    times = text.split("## Run times")[1].split("\n## ")[0]
    assert "| edge-pointer-ensemble |" not in times and "joins runs of" in times
    joined = sum("joining" in line for line in lines)
    assert joined == 2
    lines.clear()
    run_table3(plan, log=lines.append)  # everything cached: nothing trained or joined
    assert not any("joining" in line or "training in" in line for line in lines)


def test_train_refuses_an_ensemble_row() -> None:
    result = CliRunner().invoke(cli, ["train", "--row", "edge-pointer-ensemble", "--out", "x"])
    assert result.exit_code == 2 and "is an ensemble of edge-pointer-averaged" in result.output
