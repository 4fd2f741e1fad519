"""The pipeline end to end on a fixture folder: navplan train, evaluate and plan."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from translator_fixture import write_fixture_dataset
from typer.testing import CliRunner

from app.cli import app
from app.cli.common import ROOT
from app.translator.store.files import read_model_folder

runner = CliRunner()


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("cli")
    data = write_fixture_dataset(root / "data")
    out = root / "model"
    vectors = root / "tiny.glove.txt"  # GloVe format, word_dim 100: a vector for "office"
    vectors.write_text("office " + " ".join(["0.5"] * 100) + "\n", encoding="utf-8")
    result = runner.invoke(app, ["train", "--row", "ours-mask", "--data", str(data),
                                 "--out", str(out), "--epochs", "2",
                                 "--embeddings", str(vectors), "--run-dir", str(root / "run")])
    assert result.exit_code == 0, result.output
    assert "saved to" in result.output
    return data, out


def test_the_model_card_names_the_word_vectors_given(trained: tuple[Path, Path]) -> None:
    card = (trained[1] / "MODEL_CARD.md").read_text("utf-8")
    assert "started from the GloVe-format file `tiny.glove.txt`" in card


def test_evaluate_prints_the_metrics_and_writes_json(trained: tuple[Path, Path],
                                                     tmp_path: Path) -> None:
    data, model = trained
    out = tmp_path / "scores.json"
    result = runner.invoke(app, ["evaluate", "--model", str(model), "--data", str(data),
                                 "--split", "dev", "--json", str(out)])
    assert result.exit_code == 0, result.output
    for word in ("EM", "F1", "ED", "GM", "invalid", "by plan length"):
        assert word in result.output
    doc = json.loads(out.read_text())
    assert doc["n"] == 5 and {"em", "f1", "ed", "gm", "invalid", "by_length"} <= set(doc)


def test_evaluate_reads_maps_from_another_folder(trained: tuple[Path, Path],
                                                 tmp_path: Path) -> None:
    data, model = trained
    other = tmp_path / "elsewhere"
    other.mkdir()
    for suffix in ("instruction", "answer", "map"):  # no .graph lines, no maps/ folder
        (other / f"dev.{suffix}").write_bytes((data / f"dev.{suffix}").read_bytes())
    args = ["evaluate", "--model", str(model), "--data", str(other), "--split", "dev"]
    missing = runner.invoke(app, args)
    assert missing.exit_code == 1 and "two-halls" in missing.output
    result = runner.invoke(app, [*args, "--maps", str(data / "maps")])
    assert result.exit_code == 0, result.output


def test_evaluate_scores_a_finished_training_run(trained: tuple[Path, Path]) -> None:
    data, model = trained
    run = model.parent / "run"
    args = ["evaluate", "--model", str(run), "--data", str(data), "--split", "dev"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"run {run} (best epoch ") and "EM " in result.output


def test_evaluate_names_a_missing_split(trained: tuple[Path, Path]) -> None:
    data, model = trained
    result = runner.invoke(app, ["evaluate", "--model", str(model), "--data", str(data),
                                 "--split", "nosuch"])
    assert result.exit_code == 1 and "nosuch" in result.output


def test_plan_prints_plan_path_and_attention(trained: tuple[Path, Path]) -> None:
    data, model = trained
    result = runner.invoke(app, ["plan", "--model", str(model), "--map",
                                 str(data / "maps" / "two-halls.json"), "--start", "O-1",
                                 "leave to the right and turn left, room 1 on the right"])
    assert result.exit_code == 0, result.output
    assert "plan:" in result.output and "path: O-1" in result.output
    assert "(0." in result.output or "(1." in result.output  # attention weights per step
    assert result.output.startswith(f"model: {model.name}@")  # the model that planned it
    bad = runner.invoke(app, ["plan", "--model", str(model), "--map",
                              str(data / "maps" / "two-halls.json"), "--start", "Z-9", "go"])
    assert bad.exit_code == 1 and "Z-9" in bad.output


@pytest.fixture(scope="module")
def routes_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    root = tmp_path_factory.mktemp("routes")
    data = write_fixture_dataset(root / "data")
    result = runner.invoke(app, ["train", "--row", "edge-pointer-routes", "--data", str(data),
                                 "--out", str(root / "model"), "--epochs", "1",
                                 "--run-dir", str(root / "run")])
    assert result.exit_code == 0, result.output
    return data, root / "model", root / "run"


def test_evaluate_gives_maps_driven_routes_and_scores_the_other_half(
        routes_run: tuple[Path, Path, Path], tmp_path: Path) -> None:
    data, model, _ = routes_run
    out = tmp_path / "scores.json"
    args = ["evaluate", "--model", str(model), "--data", str(data), "--split", "train"]
    result = runner.invoke(app, [*args, "--routes-per-map", "2", "--json", str(out)])
    assert result.exit_code == 0, result.output
    assert "driven routes: 2 plans" in result.output  # the fixture has one map
    doc = json.loads(out.read_text())
    whole = runner.invoke(app, args)
    assert doc["routes_per_map"] == 2 and 0 < doc["n"] < int(whole.output.split("(")[1].split()[0])
    bad = runner.invoke(app, [*args, "--routes-per-map", "-1"])
    assert bad.exit_code == 2 and "--routes-per-map takes 0 or more" in bad.output


def test_routes_curve_writes_one_row_per_count(routes_run: tuple[Path, Path, Path],
                                               tmp_path: Path) -> None:
    data, _, run = routes_run
    out = tmp_path / "curve.md"
    result = runner.invoke(app, ["routes-curve", "--runs", str(run), "--data", str(data),
                                 "--split", "train", "--counts", "0", "--counts", "3",
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert "navplan routes-curve --runs" in text and "--counts 0 --counts 3" in text
    rows = [line for line in text.splitlines() if line.startswith(("| 0 |", "| 3 |"))]
    assert len(rows) == 2 and rows[0].split("|")[2].strip() == "0"
    doc = json.loads(out.with_suffix(".json").read_text())
    assert [p["routes_per_map"] for p in doc["points"]] == [0, 3]
    assert doc["points"][0]["scored"] == doc["points"][1]["scored"]
    empty = runner.invoke(app, ["routes-curve", "--runs", str(tmp_path), "--data",
                                str(data), "--split", "train", "--out", str(out)])
    assert empty.exit_code == 1 and "not a training run folder" in empty.output
    partial = tmp_path / "partial"
    partial.mkdir()
    for name in ("run.json", "featurizer.json"):
        (partial / name).write_bytes((run / name).read_bytes())
    unfinished = runner.invoke(app, ["routes-curve", "--runs", str(partial), "--data",
                                     str(data), "--split", "train", "--out", str(out)])
    assert unfinished.exit_code == 1 and "has not finished" in unfinished.output


def test_routes_curve_scores_a_model_folder_as_its_run_does(routes_run: tuple[Path, Path, Path],
                                                           tmp_path: Path) -> None:
    data, model, run = routes_run  # the model folder holds the run's best weights
    docs = []
    for folder in (run, model):
        out = tmp_path / f"{folder.name}.md"
        result = runner.invoke(app, ["routes-curve", "--runs", str(folder), "--data",
                                     str(data), "--split", "train", "--counts", "0",
                                     "--counts", "3", "--out", str(out)])
        assert result.exit_code == 0, result.output
        docs.append((out.read_text(), json.loads(out.with_suffix(".json").read_text())))
    (_, by_run), (text, by_model) = docs
    assert by_run["weights"] == "best" and by_model["weights"] == "stored"
    assert "a model folder" in text
    for a, b in zip(by_run["points"], by_model["points"], strict=True):
        assert a["scored"] == b["scored"] and abs(a["em"] - b["em"]) < 1e-9


def test_routes_curve_refine_plans_the_refined_maps_and_counts_missing_starts_as_misses(
        routes_run: tuple[Path, Path, Path], tmp_path: Path) -> None:
    from app.data.dataset import load_split
    from app.data.driven import split_for_routes
    from app.experiments.routecurve import refined_maps

    data, _, run = routes_run
    out = tmp_path / "refined.md"
    result = runner.invoke(app, ["routes-curve", "--runs", str(run), "--data", str(data),
                                 "--split", "train", "--counts", "0", "--counts", "3",
                                 "--refine", "--out", str(out)])
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert "refined into fine-grained maps" in text and "--refine" in text
    assert "| plannable |" in text
    none, three = json.loads(out.with_suffix(".json").read_text())["points"]
    assert none["plannable"] == 0 and none["em"] == 0.0 and none["scored"] > 0
    examples, maps = load_split(data, "train")
    scored, driven = split_for_routes(examples, maps, per_map=3, seed=0)
    fine = refined_maps(driven)
    assert all(any(n.place for n in m.nodes) for m in fine.values())  # fine-grained maps
    starts = {k: {n.id for n in m.nodes} for k, m in fine.items()}
    expected = sum(ex.start in starts.get(ex.map_id, ()) for ex in scored)
    assert 0 < three["plannable"] == expected <= three["scored"] == none["scored"]


def _train_ablation(tmp_path: Path, epochs: int) -> list[str]:
    """``navplan train`` of the ablation row on the fixture dataset, out and run in tmp_path."""
    data = write_fixture_dataset(tmp_path / "data")
    return ["train", "--row", "ablation", "--data", str(data), "--out", str(tmp_path / "m"),
            "--epochs", str(epochs), "--run-dir", str(tmp_path / "run")]


def test_train_takes_a_patience_and_refuses_a_negative_one(tmp_path: Path) -> None:
    args = _train_ablation(tmp_path, 3)
    bad = runner.invoke(app, [*args, "--patience", "-1"])
    assert bad.exit_code == 2 and "--patience takes 0 or more" in bad.output
    assert not (tmp_path / "run").exists()
    ok = runner.invoke(app, [*args, "--patience", "7"])
    assert ok.exit_code == 0, ok.output
    assert json.loads((tmp_path / "run" / "run.json").read_text())["train"]["patience"] == 7


def test_train_takes_a_batch_size_and_scheduled_sampling_off(tmp_path: Path) -> None:
    args = _train_ablation(tmp_path, 2)
    bad = runner.invoke(app, [*args, "--batch-size", "0"])
    assert bad.exit_code == 2 and "--batch-size takes 1 or more" in bad.output
    assert not (tmp_path / "run").exists()
    ok = runner.invoke(app, [*args, "--batch-size", "8", "--no-scheduled-sampling"])
    assert ok.exit_code == 0, ok.output
    train = json.loads((tmp_path / "run" / "run.json").read_text())["train"]
    assert train["batch_size"] == 8 and train["scheduled_sampling"] is False
    saved = json.loads((tmp_path / "m" / "config.json").read_text())
    assert saved["train"]["batch_size"] == 8


def test_train_takes_the_attention_over_the_edges(tmp_path: Path) -> None:
    data = write_fixture_dataset(tmp_path / "data")
    args = ["train", "--row", "edge-pointer-routes", "--data", str(data), "--epochs", "1",
            "--out", str(tmp_path / "m"), "--run-dir", str(tmp_path / "run")]
    bad = runner.invoke(app, [*args, "--edge-attention", "cosine"])
    assert bad.exit_code == 1 and "edge_attention must be 'additive' or 'dot'" in bad.output
    ok = runner.invoke(app, [*args, "--edge-attention", "dot"])
    assert ok.exit_code == 0, ok.output
    saved = json.loads((tmp_path / "m" / "config.json").read_text())
    assert saved["model"]["edge_attention"] == "dot"


STORE = ROOT / "model_store"


def _label(folder: Path) -> str:
    stored = read_model_folder(folder).stored
    return f"{stored.name}@{stored.version}"


@pytest.mark.skipif(not (STORE / "default").exists() or not (STORE / "default-fine").exists(),
                    reason="model_store/default or default-fine names no model folder")
def test_plan_without_a_model_plans_as_the_service_does() -> None:
    """Without --model: the service's default models, each on its kind of map (a map drawn
    to scale on its layout twin); with --model alone, that model on every map. The first
    line names the model that planned."""
    label = {name: _label(STORE / name) for name in ("default", "default-fine")}
    args = ["plan", "--start", "O-1", "leave the office and enter the kitchen"]
    for map_file, model in (("office-floor.json", "default-fine"),
                            ("office-floor-fine.json", "default-fine")):
        served = runner.invoke(app, [*args, "--map", str(ROOT / "maps" / map_file)])
        assert served.exit_code == 0, served.output
        assert served.output.startswith(f"model: {label[model]}\n"), served.output
    alone = runner.invoke(app, [*args, "--map", str(ROOT / "maps" / "office-floor.json"),
                                "--model", str(STORE / "default")])
    assert alone.output.startswith(f"model: {label['default']}\n"), alone.output
    fine_alone = runner.invoke(app, [*args, "--map", str(ROOT / "maps" / "office-floor.json"),
                                     "--model", str(STORE / "default"),
                                     "--fine-model", str(STORE / "default-fine")])
    assert fine_alone.output.startswith(f"model: {label['default-fine']}\n")
