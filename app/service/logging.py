"""Structured JSON logs: one object per line, one line per request.

>>> import io
>>> stream = io.StringIO()
>>> configure_logging("info", stream=stream)
>>> log_request(method="GET", route="/healthz", path="/healthz", status=200, seconds=0.0012,
...             client="127.0.0.1")
>>> rec = json.loads(stream.getvalue())
>>> rec["event"], rec["status"], rec["latency_ms"]
('request', 200, 1.2)
"""

from __future__ import annotations

import json
import logging
import sys
import time
from typing import IO, Any

__all__ = ["JsonFormatter", "configure_logging", "get_logger", "log_request", "uvicorn_log_config"]

ROOT_LOGGER = "navplan"
_STANDARD = set(vars(logging.makeLogRecord({}))) | {
    "message", "asctime", "taskName", "color_message"}  # uvicorn adds a coloured copy


class JsonFormatter(logging.Formatter):
    """``{"ts": ..., "level": ..., "logger": ..., "event"/"message": ..., **extra}``."""

    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "ts": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
            + f".{int(record.msecs):03d}Z",
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        for key, value in vars(record).items():
            if key not in _STANDARD and not key.startswith("_"):
                out[key] = value
        if record.exc_info:
            out["exception"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def get_logger(name: str = "") -> logging.Logger:
    return logging.getLogger(f"{ROOT_LOGGER}.{name}" if name else ROOT_LOGGER)


def configure_logging(level: str = "info", *, stream: IO[str] | None = None) -> None:
    """Send ``navplan.*`` logs as JSON lines to ``stream`` (stderr by default)."""
    logger = logging.getLogger(ROOT_LOGGER)
    handler = logging.StreamHandler(stream if stream is not None else sys.stderr)
    handler.setFormatter(JsonFormatter())
    for old in list(logger.handlers):
        if getattr(old, "_navplan", False):
            logger.removeHandler(old)
    handler._navplan = True  # type: ignore[attr-defined]
    logger.addHandler(handler)
    logger.setLevel(level.upper())
    logger.propagate = True  # so that test log capture sees records too


def log_request(*, method: str, route: str, path: str, status: int, seconds: float,
                client: str | None) -> None:
    get_logger("access").info(
        "%s %s %d", method, path, status,
        extra={"event": "request", "method": method, "route": route, "path": path,
               "status": status, "latency_ms": round(seconds * 1000, 3), "client": client})


def uvicorn_log_config(level: str) -> dict[str, Any]:
    """uvicorn's own logs (start, stop, errors) in the same JSON lines; its access log is off."""
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {"json": {"()": f"{__name__}.JsonFormatter"}},
        "handlers": {"stderr": {"class": "logging.StreamHandler", "formatter": "json",
                                "stream": "ext://sys.stderr"}},
        "loggers": {
            "uvicorn": {"handlers": ["stderr"], "level": level.upper(), "propagate": False},
            "uvicorn.error": {"level": level.upper()},
        },
    }
