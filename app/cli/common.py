"""What the translator's command modules share: the repository root and error reporting."""

from __future__ import annotations

from pathlib import Path
from typing import NoReturn

import typer

from app.data.dataset import DatasetError
from app.maps.validate import MapInvalid

__all__ = ["ROOT", "errors", "fail"]

ROOT = Path(__file__).resolve().parents[2]


def fail(message: str, code: int = 1) -> NoReturn:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def errors() -> tuple[type[Exception], ...]:
    from app.text.embeddings import EmbeddingError
    from app.translator.config import ConfigError
    from app.translator.errors import TranslatorError
    return (TranslatorError, DatasetError, MapInvalid, ConfigError, EmbeddingError, OSError)
