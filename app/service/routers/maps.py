"""``/maps``: list, read, draw, upload, replace, refine and delete maps."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, Header, Path, Query, Request, Response, status

from app.drawing.overlay import Route
from app.drawing.render import ImpossiblePlan, build_scene, render_svg, scene_to_svg
from app.graph.behavioral import PlanError
from app.maps.schema import ID_PATTERN, MAX_ROUTES
from app.maps.validate import MapInvalid, Problem, parse_document, summarize
from app.service.catalog import MapRecord
from app.service.deps import CatalogDep, WriterDep
from app.service.schemas import ErrorResponse, MapSummary, RoutesRequest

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
                      routes=counts["routes"], described_routes=counts["described_routes"],
                      landmarks=counts["landmarks"],
                      granularity=rec.granularity, read_only=rec.read_only, etag=rec.etag,
                      updated_at=rec.updated_at, warnings=rec.warnings)


async def _document(request: Request) -> Any:
    raw = await request.body()
    try:
        return parse_document(raw)
    except ValueError as err:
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


def _draw(rec: MapRecord, start: str | None, plan: str | None, path: str | None) -> str:
    behaviors = plan.replace(",", " ").split() if plan else None
    if path is None or start is None or not behaviors:
        return render_svg(rec.map, start=start, behaviors=behaviors)
    # A place-level map may fit the behaviors with several node paths: draw the one asked for.
    nodes = path.replace(",", " ").split()
    if not nodes or nodes[0] != start:
        raise ImpossiblePlan(0, f"path must begin at the start {start!r}, not "
                             f"{nodes[0] if nodes else ''!r}", "query.path")
    if len(nodes) != len(behaviors) + 1:
        raise ImpossiblePlan(0, f"path must be the start then one node per behavior: "
                             f"{len(behaviors) + 1} nodes for {len(behaviors)} behaviors, got "
                             f"{len(nodes)}", "query.path")
    try:
        rec.graph.execute(start, list(zip(behaviors, nodes[1:], strict=True)))
    except PlanError as err:
        raise ImpossiblePlan(err.index, err.reason) from None
    route = Route(start, tuple(behaviors), tuple(nodes), 1)
    return scene_to_svg(build_scene(rec.map, route))


@router.get("/{map_id}/render.svg", response_class=Response, summary="The map as SVG",
            responses={**NOT_FOUND, 200: {"content": {"image/svg+xml": {}},
                                          "description": "the drawing, with the route if asked"},
                       422: _err("unknown start node, or a plan that cannot run from it")})
async def render_map(map_id: MapIdPath, catalog: CatalogDep,
                     start: Annotated[str | None, Query(
                         pattern=ID_PATTERN, description="start node to mark")] = None,
                     plan: Annotated[str | None, Query(
                         max_length=2000, description="behaviors to draw from start, "
                         "space- or comma-separated: oor cf lt")] = None,
                     path: Annotated[str | None, Query(
                         max_length=20000, description="the node path to draw (start first); "
                         "without it the first path that fits the behaviors")] = None
                     ) -> Response:
    rec = await asyncio.to_thread(catalog.get, map_id)
    svg = await asyncio.to_thread(_draw, rec, start, plan, path)
    return Response(svg, media_type="image/svg+xml", headers={"Cache-Control": "no-cache"})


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


IfMatch = Annotated[str | None, Header(
    max_length=200, description="the map's ETag (from GET /maps/{id}): change that version "
    "only, or answer 412")]
ROUTE_WRITE: dict[int | str, dict[str, Any]] = {
    **NOT_FOUND, 403: _err("bundled maps are read-only"),
    409: _err("the map kept changing while its routes were edited"),
    412: _err("If-Match names a version the map is no longer at")}


def _version(if_match: str | None) -> tuple[str, ...] | None:
    """The etags an If-Match header names, one or a comma-separated list (quoted or not,
    weak or not); None for none or *.

    >>> _version('"0a1b"'), _version('W/"0a1b"'), _version("0a1b"), _version("*")
    (('0a1b',), ('0a1b',), ('0a1b',), None)
    >>> _version('"0a1b", W/"2c3d"')
    ('0a1b', '2c3d')
    """
    if if_match is None or if_match.strip() == "*":
        return None
    return tuple(tag.strip().removeprefix("W/").strip('"') for tag in if_match.split(",")
                 if tag.strip())


@router.post("/{map_id}/routes", response_model=MapSummary,
             summary="Add routes driven on a map (their cf counts guide its plans)",
             responses={**WRITE_ERRORS, **ROUTE_WRITE, 400: _err("the body is not JSON text")})
async def add_routes(map_id: MapIdPath, body: RoutesRequest, catalog: CatalogDep,
                     _writer: WriterDep, if_match: IfMatch = None) -> MapSummary:
    routes = [r.model_dump() for r in body.routes]
    return summary(await asyncio.to_thread(catalog.add_routes, map_id, routes,
                                           if_match=_version(if_match)))


@router.delete("/{map_id}/routes", response_model=MapSummary,
               summary="Remove driven routes from a map (all of them without index)",
               responses={**ROUTE_WRITE, 401: WRITE_ERRORS[401],
                          422: _err("an index with no route")})
async def remove_routes(map_id: MapIdPath, catalog: CatalogDep, _writer: WriterDep,
                        index: Annotated[list[int] | None, Query(
                            max_length=MAX_ROUTES, description="position of a route to "
                            "remove in the map's routes (0 first); repeat for several")] = None,
                        if_match: IfMatch = None) -> MapSummary:
    return summary(await asyncio.to_thread(catalog.remove_routes, map_id, index,
                                           if_match=_version(if_match)))


@router.post("/{map_id}/refine", status_code=status.HTTP_201_CREATED, response_model=MapSummary,
             summary="Store the fine-grained map that a map's driven routes describe",
             responses={**NOT_FOUND, 401: WRITE_ERRORS[401], 409: _err("the new id is taken"),
                        422: _err("the map has no routes, or routes that contradict: "
                                  "a problem for each route, naming what it says; from its "
                                  "layout: a node without x/y, or an edge the layout "
                                  "cannot make")})
async def refine(map_id: MapIdPath, response: Response, catalog: CatalogDep,
                 _writer: WriterDep,
                 new_id: Annotated[str | None, Query(
                     alias="id", pattern=ID_PATTERN,
                     description="id of the fine map; <map id>-fine without it")] = None,
                 from_layout: Annotated[bool, Query(
                     description="also read the corridors off the map's x/y layout (every "
                     "node needs x and y; driven routes are then optional)")] = False
                 ) -> MapSummary:
    rec, notes = await asyncio.to_thread(catalog.refine, map_id, new_id,
                                         from_layout=from_layout)
    response.headers["Location"] = f"/maps/{rec.id}"
    done = summary(rec)
    return done.model_copy(update={"warnings": [*done.warnings, *notes]})


@router.delete("/{map_id}", status_code=status.HTTP_204_NO_CONTENT, response_class=Response,
               summary="Delete an uploaded map",
               responses={**NOT_FOUND, 401: WRITE_ERRORS[401],
                          403: _err("bundled maps are read-only")})
async def delete_map(map_id: MapIdPath, catalog: CatalogDep, _writer: WriterDep) -> Response:
    await asyncio.to_thread(catalog.delete, map_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
