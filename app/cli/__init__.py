"""The ``navplan`` command line. Each command family lives in its own module."""

from __future__ import annotations

import typer

from app.cli import maps as maps_cli
from app.cli import translator as translator_cli
from app.cli.serve import serve
from app.cli.store import landmark_goals, repack

app = typer.Typer(help="navplan: navigation instructions to behavioral robot plans.",
                  no_args_is_help=True, add_completion=False)
app.add_typer(maps_cli.app, name="maps")
app.command("serve")(serve)
app.command("repack")(repack)
app.command("landmark-goals")(landmark_goals)
translator_cli.register(app)


def main() -> None:
    app()
