"""``navplan repack``: the model store's command."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from app.cli.common import errors, fail

__all__ = ["repack"]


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
