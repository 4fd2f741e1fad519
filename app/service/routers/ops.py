"""Operations: ``/healthz``, ``/readyz``, ``/metrics`` and ``/models``."""

from __future__ import annotations

from fastapi import APIRouter, Response

from app.service.deps import MetricsDep, PlannerDep, StateDep
from app.service.metrics import CONTENT_TYPE
from app.service.schemas import ErrorResponse, Health, ModelCard, Readiness

router = APIRouter(tags=["ops"])


@router.get("/healthz", response_model=Health, summary="The process is up")
async def healthz() -> Health:
    return Health()


@router.get("/readyz", response_model=Readiness, response_model_exclude_none=True,
            summary="Model and map store are loaded",
            responses={503: {"model": Readiness, "description": "not ready yet, or failed"}})
async def readyz(state: StateDep, response: Response) -> Readiness:
    maps = state.catalog is not None
    model = state.planner is not None
    if model and maps:
        return Readiness(status="ready", model=True, maps=True)
    response.status_code = 503
    if state.load_error is not None:
        return Readiness(status="failed", model=model, maps=maps, detail=state.load_error)
    return Readiness(status="loading", model=model, maps=maps, detail="the model is loading")


@router.get("/metrics", response_class=Response, summary="Prometheus text format",
            responses={200: {"content": {CONTENT_TYPE: {}}, "description": "metrics"}})
async def metrics(metrics: MetricsDep) -> Response:
    return Response(metrics.render(), media_type=CONTENT_TYPE)


@router.get("/models", response_model=ModelCard, summary="The loaded translator",
            responses={503: {"model": ErrorResponse, "description": "not loaded"}})
async def models(planner: PlannerDep) -> ModelCard:
    info = planner.info
    return ModelCard(name=info.name, version=info.version, directory=info.directory,
                     inference=planner.mode, single_engine=info.single_engine,
                     config=info.config, metrics=info.metrics,
                     card=info.card, load_seconds=round(info.load_seconds, 4),
                     warmup_seconds=round(info.warmup_seconds, 4))
