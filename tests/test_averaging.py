"""Weight averaging of a run's best and last epochs, and the table row that uses it."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from test_translator_config import _two_map_data
from translator_fixture import TINY_TRAIN, fixture_data, small, tiny_table3

from app.experiments import rows, table3
from app.experiments.table3 import run_table3
from app.translator.store.folder import load_model
from app.translator.training.averaging import (
    AVERAGED,
    RECORD,
    load_averaged_run,
    mean_state,
    tail_mean,
)
from app.translator.training.train import RunMismatch, train_run

ROWS = ("edge-pointer-wordpiece", "edge-pointer-averaged")


@pytest.fixture
def learned_vectors(monkeypatch: pytest.MonkeyPatch) -> None:
    """The rows with learned word vectors: the word-piece table is an optional extra."""
    monkeypatch.setattr(table3, "row", lambda name: replace(rows.row(name), embeddings=None))


def test_mean_state_refuses_weights_of_another_model() -> None:
    with pytest.raises(RunMismatch, match="differ"):
        mean_state({"a": torch.zeros(1)}, {"b": torch.zeros(1)})


def test_mean_state_of_three_weight_sets_is_their_mean() -> None:
    states = [{"w": torch.tensor([v, 2 * v]), "n": torch.tensor([int(v)])} for v in (1.0, 2.0, 6.0)]
    mean = mean_state(*states)
    assert torch.equal(mean["w"], torch.tensor([3.0, 6.0]))
    assert torch.equal(mean["n"], torch.tensor([1]))  # an integer buffer is the first's


def test_training_keeps_every_epochs_weights_and_tail_mean_averages_a_range(
        tmp_path: Path) -> None:
    tc = replace(TINY_TRAIN, max_epochs=3, patience=5)
    run = train_run(tmp_path, small(), tc, fixture_data(), fixture_data(), progress=False)
    assert sorted(p.name for p in (tmp_path / "epochs").iterdir()) == ["1.pt", "2.pt", "3.pt"]
    last = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["model"]
    kept = [torch.load(tmp_path / "epochs" / f"{n}.pt", weights_only=True) for n in (1, 2, 3)]
    assert all(torch.equal(last[k], kept[2][k]) for k in last)
    best = torch.load(tmp_path / "best.pt", weights_only=True)
    assert all(torch.equal(best[k], kept[run.best_epoch - 1][k]) for k in best)
    tail = tail_mean(tmp_path, 2, 3)
    key = next(k for k, v in last.items() if v.is_floating_point() and v.abs().sum() > 0)
    assert torch.allclose(tail[key], (kept[1][key] + kept[2][key]) / 2)
    assert not torch.equal(tail[key], kept[2][key])
    with pytest.raises(RunMismatch, match="epochs 4.pt"):
        tail_mean(tmp_path, 2, 4)
    with pytest.raises(ValueError, match="not a range"):
        tail_mean(tmp_path, 3, 2)


def test_the_averaged_row_reuses_the_runs_and_keeps_the_mean_only_when_dev_allows(
        tmp_path: Path, learned_vectors: None) -> None:
    data = _two_map_data(tmp_path / "data")
    plan = tiny_table3(tmp_path, data, ROWS)
    lines: list[str] = []
    text = run_table3(plan, log=lines.append).read_text()
    runs = plan.runs_dir / "table3"
    for kind in ("full", "heldout"):
        shared = runs / "edge-pointer-wordpiece" / "s0" / kind
        own = runs / "edge-pointer-averaged" / "s0" / kind
        assert (shared / AVERAGED).exists() and not (own / "done.json").exists()
        record = json.loads((shared / RECORD).read_text())
        assert record["kept"] == (record["averaged_dev_em"] >= record["best_dev_em"])
        doc = json.loads((own / "eval.json").read_text())
        assert doc["runs_of"] == "edge-pointer-wordpiece" and doc["averaging"] == record
        expected = torch.load(shared / (AVERAGED if record["kept"] else "best.pt"))
        loaded = load_averaged_run(shared).model.state_dict()
        assert all(torch.equal(loaded[k], v) for k, v in expected.items())
    assert sum("epoch 1:" in line for line in lines) == 2  # one training per kind, not two
    card = (plan.store_dir.parent / "edge-pointer-averaged" / "MODEL_CARD.md").read_text()
    assert "- Weights: the mean of epoch" in card
    _, _, stored = load_model(plan.store_dir.parent / "edge-pointer-averaged")
    assert stored.metrics["averaging"]["best_epoch"] >= 1
    assert "`edge-pointer-averaged` reuses the runs of `edge-pointer-wordpiece`" in text
    times = text.split("## Run times")[1].split("\n## ")[0]
    assert "| edge-pointer-wordpiece | full |" in times
    assert "| edge-pointer-averaged | full |" not in times  # no run time of its own


def test_an_unaveraged_run_is_not_loaded_as_averaged(tmp_path: Path) -> None:
    (tmp_path / "run.json").write_text("{}")
    with pytest.raises(RunMismatch):
        load_averaged_run(tmp_path)
