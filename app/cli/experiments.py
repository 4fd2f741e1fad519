"""``navplan table3 | routes-curve``: the Table 3 experiments and the driven-routes curve."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from app.cli.common import ROOT, errors, fail
from app.data.dataset import DEFAULT_DATA_DIR
from app.experiments.rows import GROUPS, KINDS, ROWS

__all__ = ["baselines", "routes_curve", "table3"]


def baselines(
    maps: Annotated[Path, typer.Option(help="fine-grained maps folder")] = (
        DEFAULT_DATA_DIR / "maps-fine"),
    data: Annotated[Path, typer.Option(help="dataset folder")] = DEFAULT_DATA_DIR,
    heldout: Annotated[int, typer.Option(help="held-out maps, as navplan table3 draws them")
                       ] = 10,
) -> None:
    """Print the scores of a goal + the shortest path, on dev and on the held-out maps."""
    from app.data.dataset import load_split
    from app.experiments.baselines import baseline_table
    from app.experiments.table3 import heldout_maps

    try:
        train = load_split(data, "train", maps_dir=maps)
        dev = load_split(data, "dev", maps_dir=maps)
    except errors() as err:
        fail(str(err))
    held = set(heldout_maps(train[1], count=heldout))
    for line in baseline_table(train, dev, held):
        typer.echo(line)


def table3(
    seeds: Annotated[list[int] | None, typer.Option("--seeds", help="seeds (repeatable)")
                     ] = None,
    rows: Annotated[list[str] | None, typer.Option("--rows", help="rows (repeatable)")] = None,
    group: Annotated[str | None, typer.Option(
        help=f"the rows of a group instead of --rows: {', '.join(GROUPS)}")] = None,
    data: Annotated[Path, typer.Option(help="dataset folder")] = DEFAULT_DATA_DIR,
    runs: Annotated[Path, typer.Option(help="cache of runs")] = ROOT / "runs",
    out: Annotated[Path, typer.Option(help="the report")] = ROOT / "docs" / "results.md",
    store: Annotated[Path, typer.Option(help="final models")] = ROOT / "model_store" / "table3",
    epochs: Annotated[int | None, typer.Option(help="cap on epochs per run")] = None,
    kinds: Annotated[list[str] | None, typer.Option(
        "--kinds", help="full and/or heldout (default both; one each in two processes "
        "uses two cores)")] = None,
    report_only: Annotated[bool, typer.Option(help="only rewrite the report from cached runs")
                           ] = False,
    list_rows: Annotated[bool, typer.Option(
        help="print the chosen rows, one a line, and stop")] = False,
    list_runs: Annotated[bool, typer.Option(
        help="print the run folders the chosen rows, seeds and kinds read (an ensemble "
             "row's: its members'), one a line, and stop")] = False,
    maps: Annotated[Path | None, typer.Option(
        help="train and score on these maps (e.g. DATA/maps-fine; give --runs, --store and "
             "--out of their own)")] = None,
    max_triplets: Annotated[int | None, typer.Option(
        help="every row's triplet limit (fine maps have up to 314; a longer map is cut to "
             "the limit with a warning)")] = None,
) -> None:
    """Train and evaluate every Table 3 row (cached runs are skipped) and write the report."""
    from app.experiments import rows as table_rows
    from app.experiments.plan import Table3, shown_path

    if rows and group:
        fail("give --rows or --group, not both", 2)
    try:
        chosen = (table_rows.group(group) if group else tuple(rows) if rows
                  else table_rows.default_rows(maps is not None))
        for name in chosen:
            table_rows.row(name)
    except errors() as err:
        fail(str(err), 2)
    kinds_ = tuple(kinds) if kinds else KINDS
    if bad := [k for k in kinds_ if k not in KINDS]:
        fail(f"--kinds takes full or heldout, not {', '.join(bad)}", 2)
    plan_ = Table3(data_dir=data, maps_dir=maps, runs_dir=runs, results=out, store_dir=store,
                   rows=chosen, seeds=tuple(seeds) if seeds else (0,), max_epochs=epochs,
                   kinds=kinds_, model_changes=(("max_triplets", max_triplets),)
                   if max_triplets else ())
    if list_rows or list_runs:
        for line in chosen if list_rows else [shown_path(d) for d in _run_dirs(plan_)]:
            typer.echo(line)
        return
    from app.experiments.table3 import run_table3

    try:
        path = run_table3(plan_, train=not report_only, log=typer.echo)
    except errors() as err:
        fail(str(err))
    typer.echo(f"wrote {path}")


def _run_dirs(plan: Any) -> list[Path]:
    """The run folders a plan's rows read, by kind, row and seed; an ensemble row's are its
    members' (of the seeds it joins)."""
    out = []
    for kind in plan.kinds:
        for name in plan.rows:
            r = ROWS[name]
            member = ROWS[r.members] if r.members else r
            for seed in r.member_seeds if r.members else plan.seeds:
                out.append(plan.run_dir(member.runs, seed, kind))
    return out


def routes_curve(
    runs: Annotated[list[Path] | None, typer.Option(
        "--runs", help="finished held-out-maps run folders, scored with their best epoch's "
        "weights, or model folders trained without the split's maps, such as an ensemble of "
        "such runs (repeatable; default ROW's held-out runs under runs/table3, with the "
        "weights ROW keeps)")] = None,
    row: Annotated[str, typer.Option(help="the row whose held-out runs to score")
                   ] = "edge-pointer-averaged",
    data: Annotated[Path, typer.Option(help="folder of the held-out split")
                    ] = ROOT / "runs" / "data" / "heldout",
    split: Annotated[str, typer.Option(help="the split of maps the runs never saw")
                     ] = "heldout",
    counts: Annotated[list[int] | None, typer.Option(
        "--counts", help="driven routes per map (repeatable; default 0 5 10 20 40 80)")] = None,
    seed: Annotated[int, typer.Option(help="seed of the halving")] = 0,
    refine: Annotated[bool, typer.Option(
        help="plan each map refined from its driven routes into a fine-grained map (runs of "
        "a fine-map row; ROW's default runs then lie under runs/fine/table3)")] = False,
    out: Annotated[Path, typer.Option(help="the report")] = ROOT / "docs" / "driven-routes.md",
) -> None:
    """Score held-out-maps runs on their unseen maps given 0, 5, 10, ... driven routes each."""
    from app.experiments.plan import shown_path
    from app.experiments.routecurve import COUNTS, curve_markdown, route_curve
    from app.experiments.rows import row as table_row

    try:
        scored = table_row(row)
    except errors() as err:
        fail(str(err), 2)
    table = ROOT / "runs" / ("fine/table3" if refine else "table3")
    dirs = runs or sorted(d for d in (table / scored.runs).glob("s*/heldout")
                          if (d / "done.json").exists())
    if not dirs:
        fail("no finished run folders: give --runs, or run make table3 first")
    chosen = tuple(counts) if counts else COUNTS
    if bad := [n for n in chosen if n < 0]:
        fail(f"--counts takes 0 or more, not {bad[0]}", 2)
    try:
        doc = route_curve([Path(d) for d in dirs], data, split, counts=chosen, seed=seed,
                          averaged=runs is None and scored.averaged, refine=refine)
    except errors() as err:
        fail(str(err))
    shown = [shown_path(Path(d)) for d in dirs]
    doc["runs"], doc["data"] = shown, shown_path(data)
    command = "navplan routes-curve" + (
        f" --row {row}" if runs is None else "".join(f" --runs {d}" for d in shown)) + (
        "" if counts is None else "".join(f" --counts {n}" for n in chosen)) + (
        f" --data {shown_path(data)} --refine" if refine else "")
    text = curve_markdown(doc, command)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    out.with_suffix(".json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    typer.echo(text)
    typer.echo(f"wrote {out}")
