"""``navplan train | evaluate | plan | table3 | routes-curve | ensemble``: the translator's
commands."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer

from app.data.dataset import DEFAULT_DATA_DIR, DatasetError
from app.maps.validate import MapInvalid

__all__ = ["ensemble", "evaluate", "plan", "register", "table3", "train"]

ROOT = Path(__file__).resolve().parents[2]


def _fail(message: str, code: int = 1) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _errors() -> tuple[type[Exception], ...]:
    from app.text.embeddings import EmbeddingError
    from app.translator.config import ConfigError
    from app.translator.errors import TranslatorError
    return (TranslatorError, DatasetError, MapInvalid, ConfigError, EmbeddingError, OSError)


ENGINES = ("auto", "numpy", "torch")


def _planner(model: Path, engine: str) -> Any:
    """The translator ``navplan plan`` uses: the NumPy engine where it can run the model."""
    if engine != "torch":
        from app.lite.translator import LiteTranslator, LiteUnsupported

        try:
            return LiteTranslator.load(model)
        except LiteUnsupported:
            if engine == "numpy":
                raise
    from app.translator.api import Translator

    return Translator.load(model)


def train(
    row: Annotated[str, typer.Option(help="Table 3 row: baseline, ablation, ablation-mask, "
                                     "ours-nomask, ours-mask, ours-nomask-ordered, "
                                     "ours-mask-ordered, or navplan's own: edge-pointer, "
                                     "edge-pointer-nomemory, edge-pointer-routes, "
                                     "edge-pointer-wordpiece")],
    out: Annotated[Path, typer.Option(help="model folder to write (model_store layout)")],
    data: Annotated[Path, typer.Option(help="dataset folder")] = DEFAULT_DATA_DIR,
    train_split: Annotated[str, typer.Option(help="split to train on")] = "train",
    dev_split: Annotated[str, typer.Option(help="split for early stopping")] = "dev",
    maps: Annotated[Path | None, typer.Option(help="maps folder (default DATA/maps)")] = None,
    seed: Annotated[int, typer.Option(help="seed of everything random")] = 0,
    epochs: Annotated[int | None, typer.Option(help="at most this many epochs")] = None,
    embeddings: Annotated[str | None, typer.Option(
        help="GloVe-format vector file, or 'wordpiece' (packaged MiniLM table); default "
             "the row's own (wordpiece for edge-pointer-wordpiece, else learned)")] = None,
    run_dir: Annotated[Path | None, typer.Option(
        help="checkpoint folder (default runs/train/<row>-s<seed>); rerun to resume")] = None,
) -> None:
    """Train one row (resumable), keep the best dev-EM epoch, save it to --out."""
    from app.data.dataset import load_split
    from app.experiments.table3 import model_card
    from app.translator.config import (
        row_config,
        row_embeddings,
        row_ensemble,
        row_runs,
        row_train_config,
    )
    from app.translator.evaluate import evaluate_items
    from app.translator.store.folder import save_model
    from app.translator.training.averaging import finish_run
    from app.translator.training.train import train_run

    try:
        if spec := row_ensemble(row):
            _fail(f"{row} is an ensemble of {spec[0]}, seeds "
                  f"{', '.join(map(str, spec[1]))}: train those (navplan train --row "
                  f"{spec[0]} --seed N), then join them with navplan ensemble", 2)
        mc = row_config(row)
        tc = row_train_config(row, seed=seed)
        if epochs is not None:
            tc = replace(tc, max_epochs=epochs, min_epochs=min(tc.min_epochs, epochs))
        tr = load_split(data, train_split, maps_dir=maps)
        dv = load_split(data, dev_split, maps_dir=maps)
        folder = run_dir or ROOT / "runs" / "train" / f"{row_runs(row)}-s{seed}"
        vectors = embeddings or row_embeddings(row)
        result = train_run(folder, mc, tc, tr, dv, embeddings=vectors)
        result, averaging = finish_run(row, result, result.featurizer.items(*dv))
        scores, _ = evaluate_items(result.model, result.featurizer.items(*dv))
        metrics = {dev_split: scores.headline() | {"invalid": scores.invalid},
                   "best_epoch": result.best_epoch, "wall_seconds": result.wall_seconds,
                   **({"averaging": averaging} if averaging else {})}
        save_model(out, result.model, result.featurizer, mc, tc, name=out.name,
                   metrics=metrics, card=model_card(row, mc, metrics, trained_on=train_split,
                                                    embeddings=vectors))
    except _errors() as err:
        _fail(str(err))
    typer.echo(f"{row}: best epoch {result.best_epoch}, {dev_split} EM {scores.em:.2f} "
               f"F1 {scores.f1:.2f} ED {scores.ed:.2f} GM {scores.gm:.2f}; "
               f"{result.wall_seconds / 60:.1f} min; saved to {out}")


def evaluate(
    model: Annotated[Path, typer.Option(
        help="model folder (or model_store/default), or a finished training run's folder "
             "(its best epoch's weights; torch)")],
    data: Annotated[Path, typer.Option(help="any folder in the dataset layout")],
    split: Annotated[str, typer.Option(help="split name: reads SPLIT.instruction etc.")],
    maps: Annotated[Path | None, typer.Option(help="maps folder (default DATA/maps)")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="write all scores here")
                        ] = None,
    beam: Annotated[int, typer.Option(help="beam size")] = 1,
    engine: Annotated[str, typer.Option(
        help="torch (batched), or numpy (edge pointers, one plan at a time)")] = "torch",
    routes_per_map: Annotated[int | None, typer.Option(
        help="split each map's examples in two seeded halves, give the map up to N plans "
             "of the first as driven routes, and score the second (0: no routes, same "
             "scored half)")] = None,
    routes_seed: Annotated[int, typer.Option(help="seed of that split")] = 0,
) -> None:
    """Print EM, F1, ED, GM, the share of invalid plans and accuracy by plan length."""
    from app.data.dataset import load_split

    if engine not in ("torch", "numpy"):
        _fail(f"--engine takes torch or numpy, not {engine!r}", 2)
    if routes_per_map is not None and routes_per_map < 0:
        _fail(f"--routes-per-map takes 0 or more, not {routes_per_map}", 2)
    try:
        examples, split_maps = load_split(data, split, maps_dir=maps)
        if not examples:
            _fail(f"split {split!r} in {data} has no examples")
        if routes_per_map is not None:
            from app.data.driven import split_for_routes

            examples, split_maps = split_for_routes(examples, split_maps,
                                                    per_map=routes_per_map, seed=routes_seed)
            given = sum(len(m.routes or ()) for m in split_maps.values())
            typer.echo(f"driven routes: {given} plans of the split given to their maps "
                       f"(at most {routes_per_map} a map, seed {routes_seed}); scoring the "
                       f"other half")
        run_folder = (model / "run.json").is_file()
        if engine == "numpy":
            from app.lite.translator import LiteTranslator, evaluate_examples

            if run_folder:
                _fail(f"{model} is a training run; --engine numpy reads model folders "
                      "(leave --engine out to score the run with torch)", 2)
            lite = LiteTranslator.load(model)
            name, version = lite.stored.name, lite.stored.version
            scores = evaluate_examples(lite, examples, split_maps, beam_size=beam)
        else:
            from app.translator.evaluate import evaluate_items
            from app.translator.store.folder import load_model
            from app.translator.training.train import load_run

            if run_folder:
                run = load_run(model)
                net, featurizer = run.model, run.featurizer
                name, version = str(model), f"best epoch {run.best_epoch}"
            else:
                net, featurizer, stored = load_model(model)
                name, version = stored.name, stored.version
            scores, _ = evaluate_items(net, featurizer.items(examples, split_maps),
                                       beam_size=beam)
    except _errors() as err:
        _fail(str(err))
    label = f"run {name} ({version})" if run_folder else f"model {name}@{version}"
    typer.echo(f"{label} on {data}/{split} ({scores.n} examples)")
    typer.echo(f"EM {scores.em:.2f}  F1 {scores.f1:.2f}  ED {scores.ed:.3f}  GM {scores.gm:.2f}"
               f"  invalid {scores.invalid:.2f}%  wrong only in cf counts "
               f"{scores.cf_counts_only:.2f}%")
    runs = scores.cf_runs
    if runs["runs"]:
        typer.echo(f"cf runs of the plans right but for their counts: {runs['runs']} runs, "
                   f"{runs['exact']:.2f}% of the right length, {runs['short']:.2f}% too short, "
                   f"{runs['long']:.2f}% too long; right by gold length: " + ", ".join(
                       f"{r['length']}: {r['exact']:.1f}% (n={r['n']})" for r in runs["by_gold"]))
    typer.echo("accuracy (EM) by plan length:")
    for r in scores.by_length:
        typer.echo(f"  {r['length']:>3} behaviors: {r['em']:6.2f}%  (n={r['n']})")
    if json_out is not None:
        doc = {"model": name, "version": version, "data": str(data),
               "split": split, "beam_size": beam,
               **({"routes_per_map": routes_per_map, "routes_seed": routes_seed}
                  if routes_per_map is not None else {}),
               **scores.to_dict()}
        json_out.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def _top(triplets: list[str], row: list[float], top: int) -> str:
    best = sorted(range(len(row)), key=lambda j: -row[j])[:top]
    return ", ".join(f"{triplets[j]} ({row[j]:.2f})" for j in best)


def plan(
    instruction: Annotated[str, typer.Argument(help="the navigation instruction")],
    model: Annotated[Path, typer.Option(help="model folder (or model_store/default)")],
    map_file: Annotated[Path, typer.Option("--map", help="map JSON file")],
    start: Annotated[str, typer.Option(help="start node id")],
    beam: Annotated[int, typer.Option(help="beam size (alternatives when > 1)")] = 1,
    top: Annotated[int, typer.Option(help="attended triplets shown per step")] = 3,
    engine: Annotated[str, typer.Option(
        help="auto: NumPy for edge-pointer models (no torch import, fast start), else "
             "torch; or numpy, or torch")] = "auto",
) -> None:
    """Plan one instruction: behaviors, node path, and the top attended triplets per step."""
    from app.maps.validate import load_map

    if engine not in ENGINES:
        _fail(f"--engine takes {', '.join(ENGINES)}, not {engine!r}", 2)
    try:
        translator = _planner(model, engine)
        result = translator.plan(load_map(map_file), start, instruction, beam_size=beam)
    except _errors() as err:
        _fail(str(err))
    typer.echo(f"plan: {' '.join(result.behaviors) or '(empty)'}   (log-prob {result.score:.3f})")
    typer.echo(f"path: {' -> '.join(result.path)}   goal: {result.goal}")
    if result.choices:
        typer.echo("per step: the most attended triplets, then (chose) the likeliest edges "
                   "to take")
    for t, row in enumerate(result.attention):
        label = result.behaviors[t] if t < len(result.behaviors) else "<stop>"
        typer.echo(f"  {t + 1:>2}. {label:<6} {_top(result.triplets, row, top)}")
        if t < len(result.choices):
            likely = min(top, sum(p > 0.005 for p in result.choices[t]))
            typer.echo(f"      chose  {_top(result.triplets, result.choices[t], likely)}"
                       if likely else "      chose  stop")
    for i, alt in enumerate(result.alternatives, 2):
        typer.echo(f"#{i}: {' '.join(alt.behaviors)}   (log-prob {alt.score:.3f})")
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)


def table3(
    seeds: Annotated[list[int] | None, typer.Option("--seeds", help="seeds (repeatable)")
                     ] = None,
    rows: Annotated[list[str] | None, typer.Option("--rows", help="rows (repeatable)")] = None,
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
) -> None:
    """Train and evaluate every Table 3 row (cached runs are skipped) and write the report."""
    from app.experiments.table3 import Table3, run_table3
    from app.translator.config import ROWS

    chosen = tuple(rows) if rows else tuple(ROWS)
    kinds_ = tuple(kinds) if kinds else ("full", "heldout")
    if bad := [k for k in kinds_ if k not in ("full", "heldout")]:
        _fail(f"--kinds takes full or heldout, not {', '.join(bad)}", 2)
    plan_ = Table3(data_dir=data, runs_dir=runs, results=out, store_dir=store,
                   rows=chosen, seeds=tuple(seeds) if seeds else (0,), max_epochs=epochs,
                   kinds=kinds_)
    try:
        path = run_table3(plan_, train=not report_only, log=typer.echo)
    except _errors() as err:
        _fail(str(err))
    typer.echo(f"wrote {path}")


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
    out: Annotated[Path, typer.Option(help="the report")] = ROOT / "docs" / "driven-routes.md",
) -> None:
    """Score held-out-maps runs on their unseen maps given 0, 5, 10, ... driven routes each."""
    import json

    from app.experiments.routecurve import COUNTS, curve_markdown, route_curve
    from app.translator.config import row_averaged, row_runs

    try:
        shared = row_runs(row)
    except _errors() as err:
        _fail(str(err), 2)
    dirs = runs or sorted(d for d in (ROOT / "runs" / "table3" / shared).glob("s*/heldout")
                          if (d / "done.json").exists())
    if not dirs:
        _fail("no finished run folders: give --runs, or run make table3 first")
    chosen = tuple(counts) if counts else COUNTS
    if bad := [n for n in chosen if n < 0]:
        _fail(f"--counts takes 0 or more, not {bad[0]}", 2)
    try:
        doc = route_curve([Path(d) for d in dirs], data, split, counts=chosen, seed=seed,
                          averaged=runs is None and row_averaged(row))
    except _errors() as err:
        _fail(str(err))
    from app.experiments.results import shown_path

    shown = [shown_path(Path(d)) for d in dirs]
    doc["runs"], doc["data"] = shown, shown_path(data)
    command = "navplan routes-curve" + (
        f" --row {row}" if runs is None else "".join(f" --runs {d}" for d in shown)) + (
        "" if counts is None else "".join(f" --counts {n}" for n in chosen))
    text = curve_markdown(doc, command)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    out.with_suffix(".json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    typer.echo(text)
    typer.echo(f"wrote {out}")


def ensemble(
    members: Annotated[list[Path], typer.Argument(
        help="member folders: finished run folders (averaged weights where averaging kept "
             "them, else the best epoch's) or model_store folders, all of one row")],
    out: Annotated[Path, typer.Option(help="model folder to write (model_store layout)")],
    data: Annotated[Path, typer.Option(help="dataset folder to score the ensemble on")
                    ] = DEFAULT_DATA_DIR,
    split: Annotated[list[str] | None, typer.Option(
        "--split", help="splits to score and record in metrics.json (repeatable; default "
        "dev)")] = None,
    maps: Annotated[Path | None, typer.Option(help="maps folder (default DATA/maps)")] = None,
) -> None:
    """Join trained edge pointers of one row into an ensemble folder, and score it."""
    from app.data.dataset import load_split
    from app.translator.evaluate import evaluate_items
    from app.translator.models.ensemble import ensemble_card, ensemble_of, load_member
    from app.translator.store.folder import save_model

    if len(members) < 2:
        _fail("an ensemble needs at least two member folders", 2)
    try:
        loaded = [load_member(m) for m in members]
        model = ensemble_of(loaded)
        first = loaded[0]
        scores = {}
        for name in split or ["dev"]:
            examples, split_maps = load_split(data, name, maps_dir=maps)
            result, _ = evaluate_items(model, first.featurizer.items(examples, split_maps))
            scores[name] = result.headline()
            typer.echo(f"{name}: EM {result.em:.2f}  F1 {result.f1:.2f}  ED {result.ed:.3f}  "
                       f"GM {result.gm:.2f}  ({result.n} examples)")
        from app.experiments.results import shown_path

        loaded = [replace(m, source=shown_path(Path(m.source))) for m in loaded]
        shown_data = os.path.relpath(data.resolve(), ROOT)
        metrics = {"members": [{"source": m.source, "seed": m.train_config.seed,
                                "weights": m.weights} for m in loaded],
                   "data": shown_data, "scores": scores}
        command = " ".join(["navplan ensemble", *(m.source for m in loaded),
                            f"--out {shown_path(out)}", f"--data {shown_data}",
                            *(f"--split {name}" for name in scores)])
        save_model(out, model, first.featurizer, first.model_config, first.train_config,
                   name=out.name, metrics=metrics,
                   card=ensemble_card(out.name, loaded, metrics, command))
    except _errors() as err:
        _fail(str(err))
    typer.echo(f"saved an ensemble of {len(loaded)} members to {out}")


def register(app: typer.Typer) -> None:
    """Add the translator commands to the root ``navplan`` app."""
    app.command("train")(train)
    app.command("evaluate")(evaluate)
    app.command("plan")(plan)
    app.command("table3")(table3)
    app.command("routes-curve")(routes_curve)
    app.command("ensemble")(ensemble)
