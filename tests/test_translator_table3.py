"""``navplan table3`` end to end on a four-map fixture: runs, cache, store, report, figures."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

from test_translator_config import _two_map_data
from translator_fixture import SMALL, TINY_TRAIN

from app.experiments.table3 import Table3, run_table3
from app.translator.store.folder import load_model


def test_table3_runs_caches_and_reports(tmp_path: Path) -> None:
    data = _two_map_data(tmp_path / "data")
    plan = Table3(data_dir=data, runs_dir=tmp_path / "runs", results=tmp_path / "docs" / "r.md",
                  store_dir=tmp_path / "store", rows=("ours-mask-ordered", "ablation"),
                  heldout_maps=1, max_epochs=1,
                  train_config=replace(TINY_TRAIN, batch_size=16),
                  model_changes=tuple(SMALL.items()))
    lines: list[str] = []
    report = run_table3(plan, log=lines.append)
    text = report.read_text()
    assert "Ours with mask, ordered triplets †" in text and "Ablation (instruction only) |" in text
    assert "61.17 / 93.54 / 0.75 / 61.36" in text  # the paper's figures beside ours
    assert "## Run times" in text and "## Error analysis" in text and "navplan table3" in text
    assert (tmp_path / "docs" / "attention.png").stat().st_size > 1000
    assert (tmp_path / "docs" / "position_accuracy.png").exists()
    for row in plan.rows:
        assert load_model(plan.store_dir / row)[2].name == row
    trained = sum("training in" in line for line in lines)
    assert trained == 4  # 2 rows x (full, heldout)
    lines.clear()
    run_table3(plan, log=lines.append)
    assert not any("training in" in line for line in lines)  # all cached
    # Without the run folders, a full run's record is rebuilt from its committed model.
    first = (plan.runs_dir / "table3" / "ablation" / "s0" / "full" / "eval.json").read_text()
    for row in plan.rows:
        shutil.rmtree(plan.runs_dir / "table3" / row / "s0" / "full")
    lines.clear()
    text = run_table3(plan, log=lines.append).read_text()
    assert not any("training in" in line for line in lines)
    assert sum("scoring the stored model" in line for line in lines) == 2
    rebuilt = json.loads((plan.runs_dir / "table3" / "ablation" / "s0" / "full"
                          / "eval.json").read_text())
    assert rebuilt["source"] and rebuilt["epochs"] is None
    assert rebuilt["splits"]["dev"]["em"] == json.loads(first)["splits"]["dev"]["em"]
    assert "Records rebuilt from the committed final model" in text
    # A second seed of one row's held-out run: the report over every record names the
    # command that made it and gives that row's held-out cells a spread.
    run_table3(replace(plan, seeds=(1,), rows=("ablation",), kinds=("heldout",)),
               log=lines.append)
    text = run_table3(plan, train=False).read_text()
    assert "`navplan table3 --seeds 1 --rows ablation --kinds heldout`" in text
    assert "1 for the heldout runs of ablation" in text
    summary = next(line for line in text.splitlines() if line.startswith("| `ablation` |"))
    dev, seen, unseen = summary.split(" | ")[1:4]
    assert "±" not in dev and "±" in seen and "±" in unseen
