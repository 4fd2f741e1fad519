"""``POST /plan`` and ``POST /plan/batch``."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import numpy as np
from fastapi import APIRouter, Response

from app.maps.validate import MapInvalid, Problem
from app.service.catalog import MapCatalog, MapRecord, validated
from app.service.deps import CatalogDep, MetricsDep, PlannerDep
from app.service.errors import error_body
from app.service.inference import Planner
from app.service.metrics import ServiceMetrics
from app.service.schemas import (
    Alternative,
    Attention,
    BatchItem,
    BatchRequest,
    BatchResponse,
    ErrorResponse,
    PlanRequest,
    PlanResponse,
)
from app.translator.api import PlanResult
from app.translator.plans import Rows

ERRORS: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorResponse, "description": "the body is not UTF-8 text"},
    404: {"model": ErrorResponse, "description": "unknown map_id"},
    413: {"model": ErrorResponse, "description": "body over the size limit"},
    422: {"model": ErrorResponse, "description": "invalid request, map or start node"},
    503: {"model": ErrorResponse, "description": "the model is not loaded (yet)"},
}

router = APIRouter(prefix="/plan", tags=["plan"], responses=ERRORS)

ATTENTION_DECIMALS = 5  # attention rows go out rounded: on a fine map with 314 triplets a
# plan's full-precision rows were 173 kB of JSON, twice what they are rounded


def _rounded(rows: Rows) -> list[list[float]]:
    """``rows`` rounded to :data:`ATTENTION_DECIMALS` places (each row's sum moves by at
    most ``len(row) * 5e-6``).

    >>> _rounded([[0.123456789, 0.876543211]])
    [[0.12346, 0.87654]]
    """
    return np.round(np.asarray(rows, dtype=np.float64), ATTENTION_DECIMALS).tolist()


def _json(body: PlanResponse | BatchResponse) -> Response:
    """Serialise once, in pydantic's core (the response model is already validated)."""
    return Response(body.model_dump_json(exclude_none=True), media_type="application/json")


def _inline_record(req: PlanRequest) -> MapRecord:
    assert req.map is not None
    try:
        navmap, warnings, granularity = validated(req.map.model_dump(exclude_none=True))
    except MapInvalid as err:
        raise MapInvalid([Problem(f"body.map.{p.location}", p.message, p.severity)
                          for p in err.problems]) from None
    return MapRecord(navmap, "inline", False, granularity, warnings)


def _resolve(req: PlanRequest, catalog: MapCatalog) -> MapRecord:
    return catalog.get(req.map_id) if req.map_id is not None else _inline_record(req)


async def resolve_map(req: PlanRequest, catalog: MapCatalog) -> MapRecord:
    """Bundled maps come from memory; stored and inline ones off the event loop."""
    if req.map_id is not None and req.map_id in catalog.bundled:
        return catalog.bundled[req.map_id]
    return await asyncio.to_thread(_resolve, req, catalog)


def to_response(result: PlanResult, record: MapRecord, model: str, *, attention: bool
                ) -> PlanResponse:
    places = [record.place_of[n] for n in result.path]
    return PlanResponse(
        behaviors=result.behaviors, path=result.path, goal=result.goal, places=places,
        goal_place=places[-1], score=result.score,
        attention=Attention(triplets=result.triplets, weights=_rounded(result.attention),
                            choices=_rounded(result.choices) if len(result.choices) else None)
        if attention else None,
        alternatives=[Alternative(behaviors=a.behaviors, path=a.path, goal=a.goal, score=a.score)
                      for a in result.alternatives],
        model=result.model or model, map_id=record.id, warnings=list(result.warnings),
        held_by=list(result.held), decode_steps=result.decode_steps)


async def run_plan(req: PlanRequest, record: MapRecord, planner: Planner,
                   metrics: ServiceMetrics) -> PlanResponse:
    t0 = time.perf_counter()
    result = await planner.plan(record, req.start, req.instruction, beam_size=req.beam_size)
    metrics.observe_plan(time.perf_counter() - t0, result.decode_steps or len(result.behaviors),
                         result.held)
    return to_response(result, record, planner.info.label, attention=req.attention)


@router.post("", response_model=PlanResponse, response_model_exclude_none=True,
             summary="Plan a route from an instruction")
async def plan(req: PlanRequest, catalog: CatalogDep, planner: PlannerDep,
               metrics: MetricsDep) -> Response:
    record = await resolve_map(req, catalog)
    return _json(await run_plan(req, record, planner, metrics))


def in_batch(body: ErrorResponse, index: int) -> ErrorResponse:
    """An item's error, its locations moved under the item: ``body.requests[2].start``.

    >>> from app.service.schemas import ErrorProblem
    >>> e = ErrorResponse(error="unknown_start", detail="no O-9",
    ...                   problems=[ErrorProblem(location="body.start", message="no O-9")])
    >>> in_batch(e, 2).problems[0].location
    'body.requests[2].start'
    """
    prefix = f"body.requests[{index}]"
    problems = [p.model_copy(update={"location": prefix + p.location.removeprefix("body")})
                if p.location == "body" or p.location.startswith("body.") else p
                for p in body.problems]
    return body.model_copy(update={"problems": problems})


async def _one(index: int, req: PlanRequest, catalog: MapCatalog, planner: Planner,
               metrics: ServiceMetrics) -> BatchItem:
    try:
        record = await resolve_map(req, catalog)
        response = await run_plan(req, record, planner, metrics)
    except Exception as err:
        status, body = error_body(err)
        if status == 500:
            raise
        return BatchItem(status=status, error=in_batch(body, index))
    return BatchItem(status=200, result=response)


@router.post("/batch", response_model=BatchResponse, response_model_exclude_none=True,
             summary="Plan up to 64 requests at once")
async def plan_batch(batch: BatchRequest, catalog: CatalogDep, planner: PlannerDep,
                     metrics: MetricsDep) -> Response:
    items = await asyncio.gather(*(_one(i, r, catalog, planner, metrics)
                                   for i, r in enumerate(batch.requests)))
    return _json(BatchResponse(results=list(items)))
