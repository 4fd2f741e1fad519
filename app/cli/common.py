"""What the translator's command modules share: the repository root and error reporting."""

from __future__ import annotations

from pathlib import Path
from typing import NoReturn

import typer

from app.errors import NavplanError

__all__ = ["ROOT", "errors", "fail"]

ROOT = Path(__file__).resolve().parents[2]


def fail(message: str, code: int = 1) -> NoReturn:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def errors() -> tuple[type[Exception], ...]:
    """What a command reports as one line: every error of the tree, and files."""
    return (NavplanError, OSError)
