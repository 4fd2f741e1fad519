"""Pure ASGI middleware: the request body limit, metrics plus one log line per request,
HEAD wherever GET is answered, and start-up failures told in one line."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence

from starlette.routing import BaseRoute, Match
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.service.logging import log_request
from app.service.metrics import ServiceMetrics

__all__ = ["METHODS", "BodyLimitMiddleware", "HeadAsGet", "ObserveMiddleware",
           "QuietStartupFailure", "route_template"]

# The method label takes these, and "other" for anything else: clients cannot add series.
METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"})
UNMATCHED = "<unmatched>"


def _too_large(limit: int) -> tuple[bytes, list[tuple[bytes, bytes]]]:
    body = json.dumps({"error": "body_too_large",
                       "detail": f"request body over the {limit}-byte limit",
                       "problems": []}).encode()
    return body, [(b"content-type", b"application/json"),
                  (b"content-length", str(len(body)).encode()), (b"connection", b"close")]


class BodyLimitMiddleware:
    """Answer 413 to any body over ``max_bytes``, declared or streamed, before the app runs."""

    def __init__(self, app: ASGIApp, max_bytes: int):
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            await self._reject(send)
            return
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await self._reject(send)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _reject(self, send: Send) -> None:
        body, headers = _too_large(self.max_bytes)
        await send({"type": "http.response.start", "status": 413, "headers": headers})
        await send({"type": "http.response.body", "body": body})


class HeadAsGet:
    """Answer ``HEAD`` as the same ``GET`` is answered, status and headers, with no body
    (RFC 9110, 9.3.2). Routes declare GET alone, and HEAD comes with it."""

    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "HEAD":
            await self.app(scope, receive, send)
            return

        async def headers_only(message: Message) -> None:
            if message["type"] == "http.response.body":
                if message.get("more_body", False):
                    return
                message = {"type": "http.response.body", "body": b"", "more_body": False}
            await send(message)

        await self.app({**scope, "method": "GET"}, receive, headers_only)  # a copy: the
        # outer middleware still sees the request as it came


def route_template(routes: Sequence[BaseRoute], scope: Scope) -> str:
    """The template of the route ``scope`` asks for (``/maps/{map_id}``), or ``<unmatched>``.

    Matched on the request as it came in, so that a request answered before routing (a 413)
    or by a plain Starlette route (``/docs``) counts under its route too; a path that some
    route offers for another method (a 405) counts under that route.

    >>> from starlette.routing import Route
    >>> routes = [Route("/maps/{map_id}", lambda r: None, methods=["GET"])]
    >>> [route_template(routes, {"type": "http", "path": p, "root_path": "", "method": m})
    ...  for p, m in (("/maps/a", "GET"), ("/maps/a", "BREW"), ("/nope", "GET"))]
    ['/maps/{map_id}', '/maps/{map_id}', '<unmatched>']
    """
    partial = UNMATCHED
    for route in routes:
        match, _ = route.matches(scope)
        if match == Match.FULL:
            return str(getattr(route, "path", UNMATCHED))
        if match == Match.PARTIAL and partial == UNMATCHED:
            partial = str(getattr(route, "path", UNMATCHED))
    return partial


class ObserveMiddleware:
    """Count and time every request by route template, and log it as one JSON line.

    ``routes`` are the app's routes, flat (each router's own, with its prefix).
    """

    def __init__(self, app: ASGIApp, metrics: ServiceMetrics, routes: Sequence[BaseRoute]):
        self.app = app
        self.metrics = metrics
        self.routes = routes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        status = 500
        # Routing rewrites path_params and, inside a mount, root_path: match on a copy.
        asked = {"type": "http", "path": scope["path"], "root_path": scope.get("root_path", ""),
                 "method": scope["method"]}

        async def send_status(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_status)
        finally:
            seconds = time.perf_counter() - t0
            matched = getattr(scope.get("route"), "path", None)  # set by FastAPI's routes
            route = matched if isinstance(matched, str) else route_template(self.routes, asked)
            method = scope["method"] if scope["method"] in METHODS else "other"
            self.metrics.observe_request(route, method, status, seconds)
            client = scope.get("client")
            log_request(method=scope["method"], route=route, path=scope["path"], status=status,
                        seconds=seconds, client=client[0] if client else None)


class QuietStartupFailure:
    """A start-up failure is one line, already logged: the server gets no traceback to print.

    Starlette hands the server the traceback of whatever the lifespan raised; uvicorn logs it
    and exits 3. With ``startup_error`` set, the traceback is dropped, the exit stays.
    """

    def __init__(self, app: ASGIApp, startup_error: Callable[[], str | None]):
        self.app = app
        self.startup_error = startup_error

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "lifespan":
            await self.app(scope, receive, send)
            return

        async def send_quietly(message: Message) -> None:
            if message["type"] == "lifespan.startup.failed" and self.startup_error():
                message = {**message, "message": ""}
            await send(message)

        await self.app(scope, receive, send_quietly)
