"""One place that maps the libraries' typed errors to HTTP answers.

Bad input never gets a 500 or a traceback: each known error has a status and
a stable code, and anything unexpected is logged here and answered with a
plain 500 body that names no internals.

>>> from app.service.store import MapNotFound
>>> status, body = error_body(MapNotFound("floor-9"))
>>> status, body.error, body.detail
(404, 'map_not_found', "no map with id 'floor-9'")
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from app.drawing import render
from app.errors import ModelStoreError, UnknownStart
from app.graph.behavioral import PlanError, UnknownNode
from app.maps.validate import MapInvalid
from app.service.inference import ModelNotReady
from app.service.logging import get_logger
from app.service.schemas import ErrorProblem, ErrorResponse
from app.service.store import (
    MapChanged,
    MapExists,
    MapNotFound,
    MapReadOnly,
    MapStoreError,
    MapStoreUnavailable,
)
from app.translator import errors as translator_errors

__all__ = ["ERROR_STATUS", "error_body", "install_error_handlers", "validation_problems"]

log = get_logger("errors")

# Most specific first: the first matching class decides.
ERROR_STATUS: list[tuple[type[Exception], int, str]] = [
    (MapNotFound, 404, "map_not_found"),
    (MapExists, 409, "map_exists"),
    (MapReadOnly, 403, "map_read_only"),
    (MapChanged, 412, "map_changed"),
    (MapStoreError, 409, "map_store_conflict"),
    (MapInvalid, 422, "invalid_map"),
    (UnknownStart, 422, "unknown_start"),
    (UnknownNode, 422, "unknown_node"),
    (PlanError, 422, "invalid_plan"),
    (render.RenderError, 422, "invalid_drawing"),
    (translator_errors.EmptyInstruction, 422, "empty_instruction"),
    (translator_errors.TranslatorInputError, 422, "invalid_plan_request"),
    (ModelNotReady, 503, "model_not_ready"),
    (MapStoreUnavailable, 503, "map_store_unavailable"),
    (ModelStoreError, 503, "model_not_ready"),
]

# Their messages name servers and files: the logs get them, clients a plain sentence.
LOGGED_ONLY: dict[type[Exception], str] = {
    MapStoreUnavailable: "the map store does not answer; retry shortly",
}

HTTP_CODES = {400: "bad_request", 401: "unauthorized", 403: "forbidden", 404: "not_found",
              405: "method_not_allowed", 413: "body_too_large", 503: "unavailable"}


def _problems(exc: BaseException) -> list[ErrorProblem]:
    if isinstance(exc, MapInvalid):
        return [ErrorProblem(location=p.location, message=p.message, severity=p.severity)
                for p in exc.problems]
    if isinstance(exc, UnknownStart):
        return [ErrorProblem(location=exc.location, message=str(exc))]
    if isinstance(exc, translator_errors.EmptyInstruction):  # only a plan request has one
        return [ErrorProblem(location="body.instruction", message=str(exc))]
    if isinstance(exc, render.ImpossiblePlan):
        return [ErrorProblem(location=exc.location, message=str(exc))]
    return []


def _detail(exc: BaseException, code: str) -> str:
    for cls, sentence in LOGGED_ONLY.items():
        if isinstance(exc, cls):
            log.error("%s", exc, extra={"event": code})
            return sentence
    if isinstance(exc, MapInvalid):
        n = len(exc.problems)
        return f"invalid map: {n} problem{'s' if n != 1 else ''}"
    return str(exc)


def error_body(exc: BaseException) -> tuple[int, ErrorResponse]:
    """The status and body for a known library error; 500 for anything else."""
    for cls, status, code in ERROR_STATUS:
        if isinstance(exc, cls):
            return status, ErrorResponse(error=code, detail=_detail(exc, code),
                                         problems=_problems(exc))
    return 500, ErrorResponse(error="internal_error", detail="internal error; see the logs")


def _loc(parts: tuple[Any, ...]) -> str:
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(request)"


def validation_problems(exc: RequestValidationError) -> list[ErrorProblem]:
    problems = []
    for e in exc.errors():
        msg = str(e.get("msg", "invalid"))
        msg = msg.removeprefix("Value error, ")
        loc = tuple(p for p in e.get("loc", ()) if not str(p).startswith(("function-after",
                                                                         "literal[")))
        problems.append(ErrorProblem(location=_loc(loc), message=msg))
    return problems


def _json(status: int, body: ErrorResponse, headers: dict[str, str] | None = None
          ) -> JSONResponse:
    return JSONResponse(body.model_dump(), status_code=status, headers=headers)


async def _library_error(request: Request, exc: Exception) -> JSONResponse:
    status, body = error_body(exc)
    return _json(status, body)


async def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    problems = validation_problems(exc)
    fields = ", ".join(dict.fromkeys(p.location for p in problems))
    return _json(422, ErrorResponse(error="invalid_request",
                                    detail=f"invalid request: {fields}", problems=problems))


def _allowed_methods(request: Request) -> str:
    """Every method any route offers on this path, HEAD wherever GET is (Starlette names
    only the first route's; the app keeps its routes flat in ``app.state.routes``)."""
    methods: set[str] = set()
    for route in request.app.state.routes:
        match, _ = route.matches(request.scope)
        if match != Match.NONE:
            methods |= set(getattr(route, "methods", None) or ())
    return ", ".join(sorted(methods | ({"HEAD"} if "GET" in methods else set())))


async def _http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    code = HTTP_CODES.get(exc.status_code, f"http_{exc.status_code}")
    headers = dict(exc.headers) if exc.headers else {}
    if exc.status_code == 405:
        headers["Allow"] = _allowed_methods(request)
    return _json(exc.status_code, ErrorResponse(error=code, detail=str(exc.detail)),
                 headers=headers or None)


async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    log.error("unhandled error on %s %s", request.method, request.url.path, exc_info=exc,
              extra={"event": "unhandled_error"})
    return _json(500, ErrorResponse(error="internal_error", detail="internal error; see the logs"))


def install_error_handlers(app: FastAPI) -> None:
    for cls, _, _ in ERROR_STATUS:
        app.add_exception_handler(cls, _library_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(Exception, _unexpected)
