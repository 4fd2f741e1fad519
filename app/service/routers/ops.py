"""Operations: ``/healthz``, ``/readyz``, ``/metrics`` and ``/models``.

``/healthz`` says the process answers; ``/readyz`` that it can plan: the model
is loaded and the map store answers. Both take ``HEAD`` too, for probes, as every GET
route does (:class:`app.service.middleware.HeadAsGet`).
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Response

from app.service.deps import MetricsDep, PlannerDep, StateDep
from app.service.logging import get_logger
from app.service.metrics import CONTENT_TYPE
from app.service.schemas import ErrorResponse, FineModelCard, Health, ModelCard, Readiness

router = APIRouter(tags=["ops"])
log = get_logger("ops")


@router.get("/healthz", response_model=Health, summary="The process is alive")
async def healthz() -> Health:
    return Health()


async def _store_answers(state: StateDep) -> bool:
    if state.catalog is None:
        return False
    try:
        await asyncio.to_thread(state.catalog.store.count)
    except Exception as err:
        log.error("readiness: the map store does not answer: %s", err,
                  extra={"event": "not_ready"})
        return False
    return True


@router.get("/readyz", response_model=Readiness, response_model_exclude_none=True,
            summary="The service can plan: model loaded, map store answering",
            responses={503: {"model": Readiness, "description": "not started, or store down"}})
async def readyz(state: StateDep, response: Response) -> Readiness:
    model = state.planner is not None
    maps = await _store_answers(state)
    if model and maps:
        return Readiness(status="ready", model=True, maps=True)
    response.status_code = 503
    if state.catalog is not None and not maps:
        return Readiness(status="failed", model=model, maps=False,
                         detail="the map store does not answer; see the logs")
    return Readiness(status="loading", model=model, maps=maps, detail="the service is starting")


@router.get("/metrics", response_class=Response, summary="Prometheus text format",
            responses={200: {"content": {CONTENT_TYPE: {}}, "description": "metrics"}})
async def metrics(metrics: MetricsDep) -> Response:
    return Response(metrics.render(), media_type=CONTENT_TYPE)


@router.get("/models", response_model=ModelCard, summary="The loaded translator",
            responses={503: {"model": ErrorResponse, "description": "not loaded"}})
async def models(planner: PlannerDep) -> ModelCard:
    info = planner.info
    return ModelCard(name=info.name, version=info.version, directory=info.directory,
                     inference=planner.mode, engine=info.engine,
                     config=info.config, metrics=info.metrics,
                     card=info.card, load_seconds=round(info.load_seconds, 4),
                     warmup_seconds=round(info.warmup_seconds, 4),
                     fine_model=info.fine_model or None,
                     fine=FineModelCard(name=info.fine.name, version=info.fine.version,
                                        directory=info.fine.directory, engine=info.fine.engine,
                                        config=info.fine.config, metrics=info.fine.metrics,
                                        card=info.fine.card) if info.fine else None)
