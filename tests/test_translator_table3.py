"""``navplan table3`` end to end on a four-map fixture: runs, cache, store, report, figures."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

from test_translator_config import _two_map_data
from translator_fixture import SMALL, TINY_TRAIN, fixture_data
from typer.testing import CliRunner

from app.cli import app as cli
from app.experiments.results import write_results
from app.experiments.rows import default_rows, group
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
    # Figures beside a report other than results.md carry its name: r-attention.png.
    assert (tmp_path / "docs" / "r-attention.png").stat().st_size > 1000
    assert (tmp_path / "docs" / "r-position_accuracy.png").exists()
    for row in plan.rows:
        assert load_model(plan.store_dir / row)[2].name == row
    trained = sum("training in" in line for line in lines)
    assert trained == 4  # 2 rows x (full, heldout)
    lines.clear()
    run_table3(plan, log=lines.append)
    assert not any("training in" in line for line in lines)  # all cached
    # A final model deleted while its finished run is still here is made again from it.
    before = (plan.runs_dir / "table3" / "ablation" / "s0" / "full" / "eval.json").read_text()
    version = load_model(plan.store_dir / "ablation")[2].version
    shutil.rmtree(plan.store_dir / "ablation")
    run_table3(plan, log=lines.append)
    assert load_model(plan.store_dir / "ablation")[2].version == version
    after = (plan.runs_dir / "table3" / "ablation" / "s0" / "full" / "eval.json").read_text()
    assert json.loads(after)["splits"] == json.loads(before)["splits"]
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


def _record(row: str) -> dict[str, Any]:
    scores = {"headline": {"EM": 70.0, "F1": 90.0, "ED": 0.5, "GM": 75.0}, "invalid": 0.0,
              "cf_counts_only": 12.5}
    return {"row": row, "seed": 0, "kind": "heldout", "best_epoch": 3, "epochs": 5,
            "wall_seconds": 60.0, "epoch_seconds": [12.0] * 5,
            "splits": {"dev": scores, "heldout": scores}}


def test_retired_rows_are_shown_as_historical_and_the_findings_are_kept(tmp_path: Path
                                                                        ) -> None:
    whole = Table3(data_dir=tmp_path, runs_dir=tmp_path / "runs",
                   results=tmp_path / "docs" / "results.md", store_dir=tmp_path / "store")
    assert whole.whole and "edge-pointer-countatt" in whole.report_rows
    some = replace(whole, rows=("ablation", "edge-pointer-wordpiece"))
    assert some.report_rows == ("ablation", "edge-pointer-wordpiece")  # no history then
    assert whole.model_dir("ablation") == tmp_path / "store" / "ablation"
    assert whole.model_dir("edge-pointer") == tmp_path / "edge-pointer"
    fine = replace(whole, maps_dir=tmp_path / "maps-fine")
    assert fine.model_dir("ablation") == tmp_path / "store" / "ablation"
    assert fine.model_dir("edge-pointer") == tmp_path / "store" / "edge-pointer"  # not replaced
    assert fine.model_dir("edge-pointer-fine") == tmp_path / "edge-pointer-fine"
    whole.results.parent.mkdir(parents=True)
    whole.results.write_text("# old report\n\n## Findings\n\nWritten by hand.\n")
    docs = [_record("edge-pointer-countatt"), _record("edge-pointer-wordpiece")]
    empty: tuple[list[Any], dict[str, Any]] = ([], {})
    text = write_results(whole, docs, ["map1"], {"train": empty, "dev": empty},
                         figures=False).read_text()
    assert "# old report" not in text and text.endswith("## Findings\n\nWritten by hand.\n")
    assert "| `edge-pointer-countatt` (historical) |" in text
    assert "*Historical*: `edge-pointer-countatt` was tried and not kept (see *Tried" in text
    assert "the run count's own word attention (historical) †" in text
    assert "| edge-pointer-countatt (historical) | heldout | 0 | 5 | 3 |" in text
    assert "edge-pointer-countloss" not in text  # no record of it here
    unfinished = next(line for line in text.splitlines() if line.startswith("Rows not finished"))
    assert "baseline" in unfinished and "countatt" not in unfinished
    again = write_results(whole, docs, ["map1"], {"train": empty, "dev": empty}, figures=False)
    assert again.read_text() == text  # the hand-written part is kept once, not twice


def test_the_command_lists_a_group_and_the_runs_an_ensemble_joins(tmp_path: Path) -> None:
    run = CliRunner().invoke
    listed = run(cli, ["table3", "--group", "seeds-full", "--list-rows"])
    assert listed.exit_code == 0 and listed.output.split() == list(group("seeds-full"))
    runs = run(cli, ["table3", "--rows", "edge-pointer-ensemble", "--kinds", "full",
                     "--runs", str(tmp_path), "--list-runs"])
    assert runs.exit_code == 0
    assert runs.output.split() == [str(tmp_path / "table3" / "edge-pointer-wordpiece" / f"s{s}"
                                       / "full") for s in (0, 1, 2)]
    seeds = run(cli, ["table3", "--rows", "ablation", "--seeds", "1", "--seeds", "2",
                      "--runs", str(tmp_path), "--list-runs"])
    assert len(seeds.output.split()) == 4  # two seeds, full and heldout
    both = run(cli, ["table3", "--group", "paper", "--rows", "ablation", "--list-rows"])
    assert both.exit_code == 2 and "not both" in both.output
    retired = run(cli, ["table3", "--rows", "edge-pointer-countloss", "--list-rows"])
    assert retired.exit_code == 2 and "was tried and taken out" in retired.output
    unknown = run(cli, ["table3", "--group", "best", "--list-rows"])
    assert unknown.exit_code == 2 and "unknown row group 'best'" in unknown.output


def test_a_fine_map_report_names_its_maps_and_the_command_that_rebuilds_it(tmp_path: Path
                                                                           ) -> None:
    plan = Table3(data_dir=tmp_path, maps_dir=tmp_path / "maps-fine", runs_dir=tmp_path / "rf",
                  results=tmp_path / "docs" / "fine.md", store_dir=tmp_path / "store",
                  rows=("edge-pointer-fine",), model_changes=(("max_triplets", 320),))
    empty: tuple[list[Any], dict[str, Any]] = ([], {})
    text = write_results(plan, [_record("edge-pointer-fine")], ["map1"],
                         {"train": empty, "dev": empty}, figures=False).read_text()
    head = text.splitlines()[2]
    for part in ("--rows edge-pointer-fine", "--max-triplets 320", "(Makefile: `make table3-fine`)",
                 f"--maps {tmp_path / 'maps-fine'}", f"--out {tmp_path / 'docs' / 'fine.md'}"):
        assert part in head, part
    assert "ends in the gold goal's place" in text and "place-level maps scores 0" not in text
    assert "run on the fine-grained maps of this dataset" in text
    assert "reconstructed, attribute-free" not in text
    assert "## Baselines" not in text  # no examples to score them on
    data = fixture_data()
    text = write_results(plan, [_record("edge-pointer-fine")], [data[0][0].map_id],
                         {"train": data, "dev": data}, figures=False).read_text()
    table = text[text.index("## Baselines"):].splitlines()
    gold = [line for line in table if line.startswith("| gold goal + shortest path |")]
    assert [line.split(" | ")[1] for line in gold] == ["dev (8)", "held-out maps (16)"]
    assert all(line.endswith("| 100.00 |") for line in gold)  # the gold goal is always reached
    place = replace(plan, maps_dir=None, model_changes=())
    text = write_results(place, [_record("edge-pointer-fine")], ["map1"],
                         {"train": empty, "dev": empty}, figures=False).read_text()
    assert "(Makefile: `make table3`)" in text and "--maps" not in text.splitlines()[2]
    assert "reconstructed, attribute-free" in text


def test_the_command_names_rows_only_when_they_are_not_the_kinds_default(tmp_path: Path) -> None:
    empty: tuple[list[Any], dict[str, Any]] = ([], {})
    for fine in (False, True):
        plan = Table3(data_dir=tmp_path, maps_dir=tmp_path / "maps-fine" if fine else None,
                      runs_dir=tmp_path / "r", results=tmp_path / f"{fine}.md",
                      store_dir=tmp_path / "store", rows=default_rows(fine))
        head = write_results(plan, [], [], {"train": empty, "dev": empty},
                             figures=False).read_text().splitlines()[2]
        assert "--rows" not in head, head
        fewer = replace(plan, rows=default_rows(fine)[:1])
        head = write_results(fewer, [], [], {"train": empty, "dev": empty},
                             figures=False).read_text().splitlines()[2]
        assert f"--rows {default_rows(fine)[0]}`" in head or \
            f"--rows {default_rows(fine)[0]} " in head, head
