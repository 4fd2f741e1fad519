"""Builds the FastAPI app: middleware, routers, lifespan. Nothing else lives here."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from functools import partial

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from app.service.errors import install_error_handlers
from app.service.inference import TranslatorFactory, load_translator
from app.service.logging import configure_logging
from app.service.metrics import ServiceMetrics
from app.service.middleware import (
    BodyLimitMiddleware,
    HeadAsGet,
    ObserveMiddleware,
    QuietStartupFailure,
)
from app.service.routers import docs, maps, ops, plan, web
from app.service.settings import Settings
from app.service.state import ServiceState

__all__ = ["create_app"]


def create_app(settings: Settings | None = None, *,
               translator_factory: TranslatorFactory | None = None) -> FastAPI:
    """A new app; ``translator_factory(model_dir)`` loads the translator (tests inject one;
    by default :func:`load_translator` with ``Settings.engine``)."""
    settings = settings if settings is not None else Settings()
    if translator_factory is None:
        translator_factory = partial(load_translator, engine=settings.engine,
                                     layout_twins=settings.layout_twins,
                                     named_goals=settings.named_goals,
                                     landmark_goals=settings.landmark_goals)
    configure_logging(settings.log_level)
    metrics = ServiceMetrics()
    state = ServiceState(settings, metrics, translator_factory)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        await state.start()
        try:
            yield
        finally:
            await state.stop()

    app = FastAPI(title="navplan", version="0.1.0", lifespan=lifespan,
                  separate_input_output_schemas=False, docs_url=None, redoc_url=None,
                  description="Translate navigation instructions into behavioral robot plans.")
    app.state.navplan = state
    install_error_handlers(app)
    routers = (plan.router, maps.router, ops.router, web.router, docs.router)
    for router in routers:
        app.include_router(router)
    app.mount("/static", StaticFiles(directory=web.STATIC_DIR), name="static")
    app.mount(docs.ASSETS_URL, StaticFiles(directory=docs.ASSETS_DIR), name="docs-assets")
    # Every route, flat: the app's own (docs, the mount) and each router's, prefixed.
    routes = [r for r in app.router.routes if isinstance(getattr(r, "path", None), str)]
    routes += [r for router in routers for r in router.routes]
    app.state.routes = routes  # what a 405's Allow names
    app.add_middleware(HeadAsGet)
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    app.add_middleware(ObserveMiddleware, metrics=metrics, routes=routes)
    app.add_middleware(QuietStartupFailure, startup_error=lambda: state.startup_error)
    return app
