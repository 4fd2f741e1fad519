"""``navplan serve``: run the HTTP service with uvicorn.

Flags override the ``NAVPLAN_*`` environment (see :class:`app.service.settings.Settings`).
On SIGTERM or Ctrl-C the server stops accepting connections, lets the
requests in flight finish (up to ``NAVPLAN_SHUTDOWN_TIMEOUT_S``), then exits 0.
The token is read only from ``NAVPLAN_API_TOKEN``, never from a flag, so that it
does not show in the process list.
"""

from __future__ import annotations

import signal
from pathlib import Path
from types import FrameType
from typing import Annotated, Any

import typer
from pydantic import ValidationError

__all__ = ["serve"]


def serve(
    host: Annotated[str | None, typer.Option(help="address to bind (default 127.0.0.1)")] = None,
    port: Annotated[int | None, typer.Option(help="port to bind (default 8000)")] = None,
    model_dir: Annotated[Path | None, typer.Option(
        help="translator folder (default: the one model_store/default names)")] = None,
    db: Annotated[Path | None, typer.Option(help="SQLite file of uploaded maps")] = None,
    maps_dir: Annotated[Path | None, typer.Option(
        help="bundled maps folder (default maps/)")] = None,
    worker_threads: Annotated[int | None, typer.Option(help="inference threads")] = None,
    inference: Annotated[str | None, typer.Option(help="threads or batch")] = None,
    log_level: Annotated[str | None, typer.Option(help="debug, info, warning, error")] = None,
) -> None:
    """Serve POST /plan, /maps, /metrics and the web page."""
    import uvicorn

    from app.service.logging import uvicorn_log_config
    from app.service.main import create_app
    from app.service.settings import Settings

    given: dict[str, Any] = {"host": host, "port": port, "model_dir": model_dir, "db_path": db,
                             "maps_dir": maps_dir, "worker_threads": worker_threads,
                             "inference": inference, "log_level": log_level}
    try:
        settings = Settings(**{k: v for k, v in given.items() if v is not None})
    except ValidationError as err:
        problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in err.errors())
        typer.echo(f"navplan serve: invalid settings: {problems}", err=True)
        raise typer.Exit(2) from None
    config = uvicorn.Config(
        create_app(settings), host=settings.host, port=settings.port, lifespan="on",
        access_log=False, log_config=uvicorn_log_config(settings.log_level),
        timeout_graceful_shutdown=int(settings.shutdown_timeout_s))
    # uvicorn shuts down gracefully on these signals, restores the handlers it found and
    # raises the signal again: with these handlers that last step is a clean exit 0.
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, _exit_cleanly)
    uvicorn.Server(config).run()


def _exit_cleanly(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(0)
