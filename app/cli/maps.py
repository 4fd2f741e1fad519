"""``navplan maps validate|show|render``."""

from __future__ import annotations

import typer

app = typer.Typer(help="Validate, inspect and draw map files.", no_args_is_help=True)
