"""``/maps``: list, read, upload, replace and delete maps."""

from __future__ import annotations

import asyncio
import json
from typing import Annotated, Any

from fastapi import APIRouter, Path, Request, Response, status

from app.maps.schema import ID_PATTERN
from app.maps.validate import MapInvalid, Problem, summarize
from app.service.catalog import MapRecord
from app.service.deps import CatalogDep, WriterDep
from app.service.schemas import ErrorResponse, MapSummary

MapIdPath = Annotated[str, Path(pattern=ID_PATTERN, description="the map's id")]
MAP_BODY: dict[str, Any] = {"requestBody": {
    "required": True,
    "description": "a map in the navplan format; checked by the full validator",
    "content": {"application/json": {"schema": {"$ref": "#/components/schemas/NavMap"}}}}}


def _err(what: str) -> dict[str, Any]:
    return {"model": ErrorResponse, "description": what}


NOT_FOUND: dict[int | str, dict[str, Any]] = {404: _err("no such map")}
WRITE_ERRORS: dict[int | str, dict[str, Any]] = {401: _err("missing or wrong bearer token"),
                413: _err("body over the size limit"),
                422: _err("invalid map: every problem, with its location")}

router = APIRouter(prefix="/maps", tags=["maps"],
                   responses={422: _err("invalid request or map: every problem")})


def summary(rec: MapRecord) -> MapSummary:
    counts = summarize(rec.map)
    return MapSummary(id=rec.id, nodes=counts["nodes"], edges=counts["edges"],
                      node_types=counts["node_types"], behaviors=counts["behaviors"],
                      granularity=rec.granularity, read_only=rec.read_only, etag=rec.etag,
                      updated_at=rec.updated_at, warnings=rec.warnings)


async def _document(request: Request) -> Any:
    raw = await request.body()
    try:
        return json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise MapInvalid([Problem("(body)", f"not JSON: {err}")]) from None


@router.get("", response_model=list[MapSummary], summary="Summaries of every map")
async def list_maps(catalog: CatalogDep) -> list[MapSummary]:
    return [summary(r) for r in await asyncio.to_thread(catalog.list)]


@router.post("", status_code=status.HTTP_201_CREATED, response_model=MapSummary,
             openapi_extra=MAP_BODY, summary="Upload a new map",
             responses={**WRITE_ERRORS, 409: _err("the id is taken")})
async def create_map(request: Request, response: Response, catalog: CatalogDep,
                     _writer: WriterDep) -> MapSummary:
    doc = await _document(request)
    rec = await asyncio.to_thread(catalog.create, doc)
    response.headers["Location"] = f"/maps/{rec.id}"
    return summary(rec)


@router.get("/{map_id}", summary="The map document", responses=NOT_FOUND,
            response_model=None,
            openapi_extra={"responses": {"200": {"description": "the map", "content": {
                "application/json": {"schema": {"$ref": "#/components/schemas/NavMap"}}}}}})
async def get_map(map_id: MapIdPath, catalog: CatalogDep) -> Response:
    rec = await asyncio.to_thread(catalog.get, map_id)
    return Response(rec.map.model_dump_json(exclude_none=True), media_type="application/json",
                    headers={"ETag": f'"{rec.etag}"'})


@router.put("/{map_id}", response_model=MapSummary, openapi_extra=MAP_BODY,
            summary="Replace a map (or create it)",
            responses={**WRITE_ERRORS, 201: {"model": MapSummary, "description": "created"},
                       403: _err("bundled maps are read-only")})
async def replace_map(map_id: MapIdPath, request: Request, response: Response,
                      catalog: CatalogDep, _writer: WriterDep) -> MapSummary:
    doc = await _document(request)
    rec, created = await asyncio.to_thread(catalog.replace, map_id, doc)
    if created:
        response.status_code = status.HTTP_201_CREATED
        response.headers["Location"] = f"/maps/{rec.id}"
    return summary(rec)


@router.delete("/{map_id}", status_code=status.HTTP_204_NO_CONTENT, response_class=Response,
               summary="Delete an uploaded map",
               responses={**NOT_FOUND, 401: WRITE_ERRORS[401],
                          403: _err("bundled maps are read-only")})
async def delete_map(map_id: MapIdPath, catalog: CatalogDep, _writer: WriterDep) -> Response:
    await asyncio.to_thread(catalog.delete, map_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
