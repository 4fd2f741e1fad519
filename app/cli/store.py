"""``navplan repack`` and ``navplan landmark-goals``: the model store's commands."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from app.cli.common import errors, fail
from app.data.dataset import DEFAULT_DATA_DIR
from app.translator.landmark_goals import SMOOTHING, WEIGHT

__all__ = ["landmark_goals", "repack"]


def repack(
    model: Annotated[Path, typer.Option(help="model folder (or a pointer such as "
                                             "model_store/default)")],
    weights: Annotated[str, typer.Option(help="how to store the weights: float16, or int8 "
                                              "(large matrices as int8 rows, a scale each)")],
    out: Annotated[Path | None, typer.Option(help="folder to write (default: the model "
                                                  "folder itself, replaced whole)")] = None,
) -> None:
    """Store a model folder again with other weights, the network and settings unchanged."""
    from app.translator.store.files import WEIGHTS_DTYPES, resolve_model_dir
    from app.translator.store.folder import repack_model

    if weights not in WEIGHTS_DTYPES:
        fail(f"--weights must be one of {', '.join(WEIGHTS_DTYPES)}, got {weights!r}", 2)
    try:
        source = resolve_model_dir(model)
        written = repack_model(source, out or source, weights)
    except errors() as err:
        fail(str(err))
    size = sum(f.stat().st_size for f in written.iterdir())
    typer.echo(f"wrote {written} ({weights} weights, {size / 1e6:.1f} MB)")


def landmark_goals(
    model: Annotated[Path, typer.Option(help="model folder (or a pointer such as "
                                             "model_store/default-fine)")],
    data: Annotated[Path, typer.Option(help="dataset folder")] = DEFAULT_DATA_DIR,
    maps: Annotated[Path | None, typer.Option(help="maps folder (default DATA/maps)")] = None,
    split: Annotated[str, typer.Option(help="the split to learn from: the model's "
                                            "training split")] = "train",
    weight: Annotated[float, typer.Option(help="the prior's weight against the model's "
                                               "log-probability")] = WEIGHT,
    smoothing: Annotated[float, typer.Option(help="add-k smoothing of the goal counts")
                         ] = SMOOTHING,
    drop: Annotated[bool, typer.Option("--drop", help="remove the folder's landmark goals "
                                                      "instead")] = False,
    out: Annotated[Path | None, typer.Option(help="folder to write (default: the model "
                                                  "folder itself, replaced whole)")] = None,
) -> None:
    """Give a model folder the goals its training instructions ended at, per map, by the
    landmark words of their last sentence (app/translator/landmark_goals.py)."""
    from app.data.dataset import load_split
    from app.translator.landmark_goals import LandmarkGoals
    from app.translator.store.files import resolve_model_dir
    from app.translator.store.folder import repack_model

    if not (0 < weight < 1e6 and 0 < smoothing < 1e6):
        fail(f"--weight and --smoothing must be positive, got {weight} and {smoothing}", 2)
    try:
        source = resolve_model_dir(model)
        if drop:
            written = repack_model(source, out or source, landmark_goals=None)
            typer.echo(f"wrote {written} without landmark goals")
            return
        examples, split_maps = load_split(data, split, maps_dir=maps)
        goals = LandmarkGoals.learn(examples, split_maps, weight=weight, smoothing=smoothing)
        learned = {"data": data.name, "split": split, "maps": (maps or data / "maps").name,
                   "examples": len(examples)}
        written = repack_model(source, out or source, landmark_goals=goals, learned=learned)
    except errors() as err:
        fail(str(err))
    typer.echo(f"wrote {written}: landmark goals of {len(goals.counts)} maps, {goals.pairs} "
               f"(map, word) pairs, from {len(examples)} examples of {split}")
