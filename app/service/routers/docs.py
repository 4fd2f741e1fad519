"""``/docs`` (Swagger UI) and ``/redoc``, with every script and style served from here.

FastAPI's own pages load Swagger UI and ReDoc from a CDN, so they are blank
offline. The assets come instead from the ``fastapi-offline`` package, which
ships them, mounted at ``/docs-assets``. Nothing on these pages loads from
another host: Swagger UI's validator badge and ReDoc's web fonts are off, and a
Content-Security-Policy keeps the browser on this origin (ReDoc's footer would
fetch a logo from its vendor).
"""

from __future__ import annotations

from pathlib import Path

import fastapi_offline
from fastapi import APIRouter, Request
from fastapi.openapi.docs import (
    get_redoc_html,
    get_swagger_ui_html,
    get_swagger_ui_oauth2_redirect_html,
)
from fastapi.responses import HTMLResponse

__all__ = ["ASSETS_DIR", "ASSETS_URL", "router"]

ASSETS_DIR = Path(fastapi_offline.__file__).resolve().parent / "static"
ASSETS_URL = "/docs-assets"
FAVICON_URL = "/static/favicon.svg"
OAUTH2_REDIRECT = "/docs/oauth2-redirect"
# The pages' own inline script and styles are allowed; every URL must be this origin's.
CSP = ("default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
       "img-src 'self' data:; font-src 'self' data:; worker-src 'self' blob:; "
       "connect-src 'self'")

router = APIRouter(include_in_schema=False)


def _local_only(page: HTMLResponse) -> HTMLResponse:
    page.headers["Content-Security-Policy"] = CSP
    return page


def _here(request: Request, path: str) -> str:
    """``path`` on this service, behind whatever prefix a proxy mounts it at."""
    return request.scope.get("root_path", "") + path


@router.get("/docs", response_class=HTMLResponse)
async def swagger_ui(request: Request) -> HTMLResponse:
    return _local_only(get_swagger_ui_html(
        openapi_url=_here(request, request.app.openapi_url or "/openapi.json"),
        title=f"{request.app.title} - Swagger UI",
        swagger_js_url=_here(request, f"{ASSETS_URL}/swagger-ui-bundle.js"),
        swagger_css_url=_here(request, f"{ASSETS_URL}/swagger-ui.css"),
        swagger_favicon_url=_here(request, FAVICON_URL),
        oauth2_redirect_url=_here(request, OAUTH2_REDIRECT),
        swagger_ui_parameters={"validatorUrl": None}))  # the badge asks a public validator


@router.get(OAUTH2_REDIRECT, response_class=HTMLResponse)
async def swagger_ui_redirect() -> HTMLResponse:
    return get_swagger_ui_oauth2_redirect_html()


@router.get("/redoc", response_class=HTMLResponse)
async def redoc(request: Request) -> HTMLResponse:
    spec, title = request.app.openapi_url or "/openapi.json", f"{request.app.title} - ReDoc"
    return _local_only(get_redoc_html(
        openapi_url=_here(request, spec), title=title,
        redoc_js_url=_here(request, f"{ASSETS_URL}/redoc.standalone.js"),
        redoc_favicon_url=_here(request, FAVICON_URL), with_google_fonts=False))
