"""``navplan serve``: run the HTTP service with uvicorn, in one process or several.

Flags override the ``NAVPLAN_*`` environment (see :class:`app.service.settings.Settings`).
Before any worker starts, the map store is opened once (its schema migrated);
a database that cannot be used ends the command with exit code 3 and one line
that names ``NAVPLAN_DB_PATH`` or ``NAVPLAN_DATABASE_URL``.

With ``--workers N`` (``NAVPLAN_WORKERS``) a supervisor binds the port and
starts N server processes on it, each loading its own model; the flags reach
them as ``NAVPLAN_*`` variables. A worker that dies is replaced; one that
fails at start-up stops them all (exit code 3). The workers count their metrics into one
directory, ``PROMETHEUS_MULTIPROC_DIR`` where it is set (emptied first), else a temporary
one, so that a scrape of any worker reads the whole service.

On SIGTERM or Ctrl-C the server stops accepting connections, lets the
requests in flight finish (up to ``NAVPLAN_SHUTDOWN_TIMEOUT_S``), then exits 0.
The token and the database URL are read only from the environment, never from
a flag, so that they do not show in the process list.
"""

from __future__ import annotations

import os
import signal
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Annotated, Any

import typer
from pydantic import ValidationError

if TYPE_CHECKING:
    from app.service.settings import Settings

__all__ = ["serve"]

APP_FACTORY = "app.service.main:create_app"  # what each worker process builds its app with
STARTUP_FAILURE = 3  # uvicorn's exit code for a server that could not start


def serve(
    host: Annotated[str | None, typer.Option(help="address to bind (default 127.0.0.1)")] = None,
    port: Annotated[int | None, typer.Option(help="port to bind (default 8000)")] = None,
    model_dir: Annotated[Path | None, typer.Option(
        help="translator folder (default: the one model_store/default names)")] = None,
    db: Annotated[Path | None, typer.Option(
        help="SQLite file of uploaded maps (NAVPLAN_DATABASE_URL selects PostgreSQL)")] = None,
    maps_dir: Annotated[Path | None, typer.Option(
        help="bundled maps folder (default maps/)")] = None,
    workers: Annotated[int | None, typer.Option(
        help="server processes, each loading its own model (default 1)")] = None,
    worker_threads: Annotated[int | None, typer.Option(help="inference threads")] = None,
    inference: Annotated[str | None, typer.Option(help="threads or batch")] = None,
    log_level: Annotated[str | None, typer.Option(help="debug, info, warning, error")] = None,
) -> None:
    """Serve POST /plan, /maps, /metrics and the web page."""
    given: dict[str, Any] = {"host": host, "port": port, "model_dir": model_dir, "db_path": db,
                             "maps_dir": maps_dir, "workers": workers,
                             "worker_threads": worker_threads, "inference": inference,
                             "log_level": log_level}
    given = {k: v for k, v in given.items() if v is not None}
    settings = _settings(given)
    _check_store(settings)
    if settings.workers == 1:
        _serve_here(settings)
        return
    # Each worker reads its settings from the environment, as this process did, flags included.
    os.environ.update({f"NAVPLAN_{k.upper()}": str(v) for k, v in given.items()})
    if _supervise(settings) == STARTUP_FAILURE:
        raise typer.Exit(STARTUP_FAILURE)


def _settings(given: dict[str, Any]) -> Settings:
    from app.service.settings import Settings

    try:
        return Settings(**given)
    except ValidationError as err:
        problems = "; ".join(
            (f"{'.'.join(map(str, e['loc']))}: " if e["loc"] else "")
            + e["msg"].removeprefix("Value error, ") for e in err.errors())
        typer.echo(f"navplan serve: invalid settings: {problems}", err=True)
        raise typer.Exit(2) from None


def _check_store(settings: Settings) -> None:
    """Open the map store once (migrating it) so that a bad database is one clear line."""
    from app.service.store import MapStoreUnavailable, open_store

    try:
        open_store(settings).close()
    except MapStoreUnavailable as err:
        typer.echo(f"navplan serve: {err}", err=True)
        raise typer.Exit(STARTUP_FAILURE) from None


def _config(settings: Settings, app: Any, **more: Any) -> Any:
    import uvicorn

    from app.service.logging import uvicorn_log_config

    return uvicorn.Config(
        app, host=settings.host, port=settings.port, lifespan="on", access_log=False,
        http=settings.http, loop=settings.loop,
        log_config=uvicorn_log_config(settings.log_level),
        timeout_graceful_shutdown=int(settings.shutdown_timeout_s), **more)


def _serve_here(settings: Settings) -> None:
    import uvicorn

    from app.service.main import create_app

    config = _config(settings, create_app(settings))
    # uvicorn shuts down gracefully on these signals, restores the handlers it found and
    # raises the signal again: with these handlers that last step is a clean exit 0.
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, _exit_cleanly)
    uvicorn.Server(config).run()


def _supervise(settings: Settings) -> int:
    """Run ``settings.workers`` server processes on one socket until SIGTERM or SIGINT.

    Return STARTUP_FAILURE when a worker could not start, else 0.
    """
    from uvicorn.supervisors import Multiprocess

    config = _config(settings, APP_FACTORY, factory=True, workers=settings.workers)
    supervisor = Multiprocess(config, sockets=[config.bind_socket()])
    with _metrics_dir():
        supervisor.run()
    failed = any(p.exitcode == STARTUP_FAILURE for p in supervisor.processes)
    return STARTUP_FAILURE if failed else 0


@contextmanager
def _metrics_dir() -> Iterator[Path]:
    """The directory the workers count their metrics in, as the workers will find it."""
    from app.service.metrics import MULTIPROCESS_DIR

    given = os.environ.get(MULTIPROCESS_DIR)
    if given:
        folder = Path(given)
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("*.db"):  # counts of an earlier run would add to these
            old.unlink()
        yield folder
        return
    with tempfile.TemporaryDirectory(prefix="navplan-metrics-") as scratch:
        os.environ[MULTIPROCESS_DIR] = scratch
        try:
            yield Path(scratch)
        finally:
            del os.environ[MULTIPROCESS_DIR]


def _exit_cleanly(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(0)
