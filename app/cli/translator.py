"""``navplan train | evaluate | plan | ensemble``, and the experiments' ``table3`` and
``routes-curve`` (:mod:`app.cli.experiments`): the translator's commands."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any, cast

import typer

from app.cli.common import ROOT, errors, fail
from app.cli.experiments import baselines, routes_curve, table3
from app.data.dataset import DEFAULT_DATA_DIR
from app.experiments.rows import ROWS, Row
from app.translator.config import ModelConfig, TrainConfig

__all__ = ["ensemble", "evaluate", "plan", "register", "train"]



def _train_config(tc: TrainConfig, *, epochs: int | None, patience: int | None,
                  batch_size: int | None, scheduled_sampling: bool | None) -> TrainConfig:
    """The row's training configuration with the options given on the command line."""
    if epochs is not None:
        tc = replace(tc, max_epochs=epochs, min_epochs=min(tc.min_epochs, epochs))
    if patience is not None and patience < 0:
        fail(f"--patience takes 0 or more, not {patience}", 2)
    if batch_size is not None and batch_size < 1:
        fail(f"--batch-size takes 1 or more, not {batch_size}", 2)
    changes: dict[str, Any] = {"patience": patience, "batch_size": batch_size,
                               "scheduled_sampling": scheduled_sampling}
    return replace(tc, **{k: v for k, v in changes.items() if v is not None})


def _trainable(name: str) -> Row:
    """The Table 3 row ``name``, unless it is an ensemble, which is joined, not trained."""
    from app.experiments.rows import row

    r = row(name)
    if r.members:
        fail(f"{name} is an ensemble of {r.members}, seeds "
             f"{', '.join(map(str, r.member_seeds))}: train those (navplan train --row "
             f"{r.members} --seed N), then join them with navplan ensemble", 2)
    return r


def _model_config(mc: ModelConfig, edge_attention: str | None) -> ModelConfig:
    """A row's model config with the attention over the edges given (ModelConfig checks
    the value)."""
    return mc if edge_attention is None else replace(mc, edge_attention=cast(Any,
                                                                              edge_attention))


def train(
    row: Annotated[str, typer.Option(help=f"Table 3 row: {', '.join(ROWS)}")],
    out: Annotated[Path, typer.Option(help="model folder to write (model_store layout)")],
    data: Annotated[Path, typer.Option(help="dataset folder")] = DEFAULT_DATA_DIR,
    train_split: Annotated[str, typer.Option(help="split to train on")] = "train",
    dev_split: Annotated[str, typer.Option(help="split for early stopping")] = "dev",
    maps: Annotated[Path | None, typer.Option(help="maps folder (default DATA/maps)")] = None,
    seed: Annotated[int, typer.Option(help="seed of everything random")] = 0,
    epochs: Annotated[int | None, typer.Option(help="at most this many epochs")] = None,
    patience: Annotated[int | None, typer.Option(
        help="stop after this many epochs without a better dev EM (default: the row's)")
                        ] = None,
    embeddings: Annotated[str | None, typer.Option(
        help="GloVe-format vector file, or 'wordpiece' (packaged MiniLM table); default "
             "the row's own (wordpiece for edge-pointer-wordpiece, else learned)")] = None,
    run_dir: Annotated[Path | None, typer.Option(
        help="checkpoint folder (default runs/train/<row>-s<seed>); rerun to resume")] = None,
    batch_size: Annotated[int | None, typer.Option(
        help="examples per update (default: the row's)")] = None,
    scheduled_sampling: Annotated[bool | None, typer.Option(
        "--scheduled-sampling/--no-scheduled-sampling",
        help="feed the decoder its own choices in training (default: the row's)")] = None,
    edge_attention: Annotated[str | None, typer.Option(
        help="an edge decoder's attention over the edges: additive or dot (default: the "
             "row's); give another --run-dir than the row's")] = None,
) -> None:
    """Train one row (resumable), keep the best dev-EM epoch, save it to --out."""
    from app.data.dataset import load_split
    from app.experiments.table3 import model_card
    from app.translator.evaluate import evaluate_items
    from app.translator.store.folder import save_model
    from app.translator.training.averaging import finish_run
    from app.translator.training.train import train_run

    try:
        r = _trainable(row)
        mc = _model_config(r.model, edge_attention)
        tc = _train_config(r.train_config(seed=seed), epochs=epochs, patience=patience,
                           batch_size=batch_size, scheduled_sampling=scheduled_sampling)
        tr = load_split(data, train_split, maps_dir=maps)
        dv = load_split(data, dev_split, maps_dir=maps)
        folder = run_dir or ROOT / "runs" / "train" / f"{r.runs}-s{seed}"
        vectors = embeddings or r.embeddings
        result = train_run(folder, mc, tc, tr, dv, embeddings=vectors)
        result, averaging = finish_run(result, result.featurizer.items(*dv), averaged=r.averaged)
        scores, _ = evaluate_items(result.model, result.featurizer.items(*dv))
        metrics = {dev_split: scores.headline() | {"invalid": scores.invalid},
                   "best_epoch": result.best_epoch, "wall_seconds": result.wall_seconds,
                   **({"averaging": averaging} if averaging else {})}
        card = model_card(row, mc, metrics, trained_on=train_split, embeddings=vectors,
                          fine=any(m.declares_places for m in tr[1].values()))
        save_model(out, result.model, result.featurizer, mc, tc, name=out.name,
                   metrics=metrics, card=card, weights_dtype=r.weights)
    except errors() as err:
        fail(str(err))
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
    routes_per_map: Annotated[int | None, typer.Option(
        help="split each map's examples in two seeded halves, give the map up to N plans "
             "of the first as driven routes, and score the second (0: no routes, same "
             "scored half)")] = None,
    routes_seed: Annotated[int, typer.Option(help="seed of that split")] = 0,
) -> None:
    """Print EM, F1, ED, GM, the share of invalid plans and accuracy by plan length."""
    from app.data.dataset import load_split

    if routes_per_map is not None and routes_per_map < 0:
        fail(f"--routes-per-map takes 0 or more, not {routes_per_map}", 2)
    try:
        examples, split_maps = load_split(data, split, maps_dir=maps)
        if not examples:
            fail(f"split {split!r} in {data} has no examples")
        if routes_per_map is not None:
            from app.data.driven import split_for_routes

            examples, split_maps = split_for_routes(examples, split_maps,
                                                    per_map=routes_per_map, seed=routes_seed)
            given = sum(len(m.routes or ()) for m in split_maps.values())
            typer.echo(f"driven routes: {given} plans of the split given to their maps "
                       f"(at most {routes_per_map} a map, seed {routes_seed}); scoring the "
                       f"other half")
        run_folder = (model / "run.json").is_file()
        name, version, scores = _score(model, examples, split_maps, beam, run_folder)
    except errors() as err:
        fail(str(err))
    label = f"run {name} ({version})" if run_folder else f"model {name}@{version}"
    typer.echo(f"{label} on {data}/{split} ({scores.n} examples)")
    _echo_scores(scores)
    if json_out is not None:
        doc = {"model": name, "version": version, "data": str(data),
               "split": split, "beam_size": beam,
               **({"routes_per_map": routes_per_map, "routes_seed": routes_seed}
                  if routes_per_map is not None else {}),
               **scores.to_dict()}
        json_out.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def _score(model: Path, examples: Any, split_maps: Any, beam: int,
           run_folder: bool) -> tuple[str, str, Any]:
    """``(name, version, scores)`` of a model folder or a finished run on the examples."""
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
    scores, _ = evaluate_items(net, featurizer.items(examples, split_maps), beam_size=beam)
    return name, version, scores


def _echo_scores(scores: Any) -> None:
    """The figures ``navplan evaluate`` prints: headline, cf runs, EM by plan length."""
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


def _top(triplets: list[str], row: list[float], top: int) -> str:
    best = sorted(range(len(row)), key=lambda j: -row[j])[:top]
    return ", ".join(f"{triplets[j]} ({row[j]:.2f})" for j in best)


def plan(
    instruction: Annotated[str, typer.Argument(help="the navigation instruction")],
    map_file: Annotated[Path, typer.Option("--map", help="map JSON file")],
    start: Annotated[str, typer.Option(help="start node id")],
    model: Annotated[Path | None, typer.Option(
        help="model folder, or a pointer file such as model_store/default (default: the "
             "service's models, model_store/default and model_store/default-fine)")] = None,
    fine_model: Annotated[Path | None, typer.Option(
        help="the model for fine-grained maps, which also plans place-level maps drawn to "
             "scale on their layout twin (default: model_store/default-fine where --model "
             "is not given; with --model alone, that model plans every map)")] = None,
    beam: Annotated[int, typer.Option(help="beam size (alternatives when > 1)")] = 1,
    top: Annotated[int, typer.Option(help="attended triplets shown per step")] = 3,
) -> None:
    """Plan one instruction: behaviors, node path, and the top attended triplets per step.
    Without --model it plans as the service does by default, with the model of the map's
    kind."""
    from app.maps.validate import load_map
    from app.service.inference import load_translator, resolve_fine_model_dir, resolve_model_dir

    store = ROOT / "model_store"
    try:
        fine = resolve_fine_model_dir(fine_model, store) if fine_model is not None or \
            model is None else None
        translator = load_translator(resolve_model_dir(model, store), "torch", fine)
        result = translator.plan(load_map(map_file), start, instruction, beam_size=beam)
    except errors() as err:
        fail(str(err))
    typer.echo(f"model: {result.model}")
    typer.echo(f"plan: {' '.join(result.behaviors) or '(empty)'}   (log-prob {result.score:.3f})")
    typer.echo(f"path: {' -> '.join(result.path)}   goal: {result.goal}")
    if len(result.choices):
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
    from app.translator.store.folder import save_model
    from app.translator.training.members import ensemble_card, ensemble_of, load_member

    if len(members) < 2:
        fail("an ensemble needs at least two member folders", 2)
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
        from app.experiments.plan import shown_path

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
    except errors() as err:
        fail(str(err))
    typer.echo(f"saved an ensemble of {len(loaded)} members to {out}")


def register(app: typer.Typer) -> None:
    """Add the translator commands to the root ``navplan`` app."""
    app.command("train")(train)
    app.command("evaluate")(evaluate)
    app.command("plan")(plan)
    app.command("table3")(table3)
    app.command("routes-curve")(routes_curve)
    app.command("baselines")(baselines)
    app.command("ensemble")(ensemble)
