"""The maps the service can plan on: bundled read-only files over an uploaded-map store.

The catalog validates every write before it reaches the store, so a failed
upload leaves the store exactly as it was. Parsed maps are cached by etag, and
every read first asks the store for the map's current etag (one primary-key
lookup): a map that another worker or replica replaced or deleted is never
served from the cache.

>>> import tempfile, pathlib
>>> from app.service.store import SQLiteMapStore
>>> doc = {"id": "tiny", "nodes": [{"id": "O-1", "type": "office"},
...        {"id": "C-1", "type": "corridor"}],
...        "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"}]}
>>> with tempfile.TemporaryDirectory() as d:
...     cat = MapCatalog(SQLiteMapStore(pathlib.Path(d) / "m.sqlite3"), {})
...     rec = cat.create(doc)
...     again = cat.get("tiny")
...     cat.close()
>>> rec.etag == again.etag, again.read_only, sorted(again.node_ids)
(True, False, ['C-1', 'O-1'])
"""

from __future__ import annotations

import hashlib
import json
import re
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

from app.graph.behavioral import BehavioralGraph
from app.maps.schema import NavMap
from app.maps.validate import MapInvalid, Problem, load_map, validate_map
from app.refine import refine_map
from app.refine.orient import refine_layout
from app.service.store import (
    MapChanged,
    MapExists,
    MapNotFound,
    MapReadOnly,
    MapStore,
    StoredMap,
)
from app.service.store_base import utc_now

__all__ = ["IdMismatch", "MapCatalog", "MapRecord", "canonical", "load_bundled"]

_ROUTE_AT = re.compile(r"routes\[(\d+)\](.*)", re.S)


class IdMismatch(MapInvalid):
    """``PUT /maps/{id}`` with a body whose ``id`` differs."""

    def __init__(self, path_id: str, body_id: str):
        super().__init__([Problem("id", f"map id {body_id!r} does not match the URL's "
                                  f"{path_id!r}")])


def canonical(navmap: NavMap) -> tuple[str, str]:
    """The map's canonical JSON text and its etag (a content hash)."""
    text = navmap.model_dump_json(exclude_none=True)
    return text, hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass(frozen=True, eq=False)
class MapRecord:
    """One parsed, valid map with what the service needs about it."""

    map: NavMap
    etag: str
    read_only: bool
    granularity: str
    warnings: list[str] = field(default_factory=list)
    updated_at: str | None = None

    @property
    def id(self) -> str:
        return self.map.id

    @cached_property
    def node_ids(self) -> frozenset[str]:
        return frozenset(n.id for n in self.map.nodes)

    @cached_property
    def graph(self) -> BehavioralGraph:
        return BehavioralGraph(self.map)

    @cached_property
    def place_of(self) -> dict[str, str]:
        """Each node's place (itself on a place-level map): what ``/plan`` answers as
        ``places``, without building the graph for an inline map."""
        return {n.id: n.place_id for n in self.map.nodes}


def _record(navmap: NavMap, *, read_only: bool, updated_at: str | None = None) -> MapRecord:
    report = validate_map(navmap.model_dump(exclude_none=True))
    if not report.ok:
        raise MapInvalid(report.errors)
    _, etag = canonical(navmap)
    return MapRecord(navmap, etag, read_only, report.granularity or "place-level",
                     [str(w) for w in report.warnings], updated_at)


def validated(doc: Any) -> tuple[NavMap, list[str], str]:
    """Validate a raw document strictly; raise :class:`MapInvalid` with every problem."""
    report = validate_map(doc, strict=True)
    if not report.ok or report.map is None:
        raise MapInvalid(report.errors)
    return report.map, [str(w) for w in report.warnings], report.granularity or "place-level"


def _in_request(problem: Problem, held: int) -> Problem:
    """A problem of the combined routes, located in a request that adds to ``held`` routes.

    >>> str(_in_request(Problem("routes[7].plan", "bad"), 5))
    'routes[2].plan: bad'
    """
    match = _ROUTE_AT.match(problem.location)
    if match is None or int(match[1]) < held:
        return problem
    return replace(problem, location=f"routes[{int(match[1]) - held}]{match[2]}")


def load_bundled(directory: Path) -> dict[str, NavMap]:
    """Every ``*.json`` map of a folder; a broken bundled file stops the service."""
    maps: dict[str, NavMap] = {}
    for path in sorted(directory.glob("*.json")) if directory.is_dir() else []:
        navmap = load_map(path)
        if navmap.id in maps:
            raise MapInvalid([Problem(str(path), f"map id {navmap.id!r} is bundled twice")])
        maps[navmap.id] = navmap
    return maps


def _no_route(index: int, map_id: str, held: int) -> str:
    """Why ``index`` names no driven route of a map that holds ``held`` of them."""
    if index < 0:
        return f"{index} is not a route position (0 or more)"
    if not held:
        return f"no route {index}: map {map_id!r} has no routes"
    return (f"no route {index}: map {map_id!r} has {held} route{'s' if held > 1 else ''} "
            f"(0 to {held - 1})")


class MapCatalog:
    """Bundled maps (read-only, in memory) layered over a :class:`MapStore`."""

    def __init__(self, store: MapStore, bundled: dict[str, NavMap], *, cache_size: int = 256):
        self.store = store
        self.bundled = {k: _record(v, read_only=True) for k, v in bundled.items()}
        self._cache: OrderedDict[str, MapRecord] = OrderedDict()
        self._cache_size = cache_size
        self._lock = threading.Lock()

    def get(self, map_id: str) -> MapRecord:
        if map_id in self.bundled:
            return self.bundled[map_id]
        etag = self.store.etag(map_id)
        if etag is None:
            raise MapNotFound(map_id)
        hit = self._cached(map_id, etag)
        if hit is not None:
            return hit
        row = self.store.get(map_id)
        if row is None:  # deleted between the two reads
            raise MapNotFound(map_id)
        return self._parsed(row)

    def _cached(self, map_id: str, etag: str) -> MapRecord | None:
        with self._lock:
            hit = self._cache.get(map_id)
            if hit is None or hit.etag != etag:
                return None
            self._cache.move_to_end(map_id)
            return hit

    def _parsed(self, row: StoredMap) -> MapRecord:
        """The record of a stored row: from the cache while its etag holds, else parsed."""
        hit = self._cached(row.id, row.etag)
        if hit is not None:
            return hit
        navmap, warnings, granularity = validated(json.loads(row.doc))
        rec = MapRecord(navmap, row.etag, False, granularity, warnings, row.updated_at)
        with self._lock:
            self._cache[row.id] = rec
            self._cache.move_to_end(row.id)
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        return rec

    def list(self) -> list[MapRecord]:
        uploaded = [self._parsed(row) for row in self.store.list() if row.id not in self.bundled]
        return sorted([*self.bundled.values(), *uploaded], key=lambda r: r.id)

    def count(self) -> int:
        return len(self.bundled) + self.store.count()

    def create(self, doc: Any) -> MapRecord:
        """Validate and add a new map; raise MapInvalid or MapExists, changing nothing."""
        navmap, _, _ = validated(doc)
        if navmap.id in self.bundled:
            raise MapExists(navmap.id, bundled=True)
        text, etag = canonical(navmap)
        self.store.insert(navmap.id, text, etag)
        return self._written(navmap.id, text, etag)

    def replace(self, map_id: str, doc: Any) -> tuple[MapRecord, bool]:
        """Validate and add or replace ``map_id``; return the record and whether it is new."""
        navmap, _, _ = validated(doc)
        if navmap.id != map_id:
            raise IdMismatch(map_id, navmap.id)
        if map_id in self.bundled:
            raise MapReadOnly(map_id)
        text, etag = canonical(navmap)
        created = self.store.upsert(map_id, text, etag)
        return self._written(map_id, text, etag), created

    def _written(self, map_id: str, text: str, etag: str) -> MapRecord:
        """The record of what a write just stored: read back, or, where another write or
        a delete came between the two, made from what this one wrote (it did happen)."""
        try:
            rec = self.get(map_id)
        except MapNotFound:
            rec = None
        if rec is not None and rec.etag == etag:
            return rec
        return self._parsed(StoredMap(map_id, text, etag, utc_now()))

    def add_routes(self, map_id: str, routes: Sequence[Any], *,
                   if_match: str | Sequence[str] | None = None) -> MapRecord:
        """Append driven routes to an uploaded map, validated with it."""
        return self._edit_routes(map_id, lambda held: [*held, *routes], if_match=if_match)

    def remove_routes(self, map_id: str, indices: Sequence[int] | None = None, *,
                      if_match: str | Sequence[str] | None = None) -> MapRecord:
        """Remove the driven routes at ``indices`` (every route for None)."""
        def keep(held: Sequence[Any]) -> Sequence[Any]:
            if indices is None:
                return []
            missing = sorted({i for i in indices if not 0 <= i < len(held)})
            if missing:
                raise MapInvalid([Problem("query.index", _no_route(i, map_id, len(held)))
                                  for i in missing])
            drop = set(indices)
            return [r for i, r in enumerate(held) if i not in drop]
        return self._edit_routes(map_id, keep, if_match=if_match)

    def _edit_routes(self, map_id: str, edit: Callable[[Sequence[Any]], Sequence[Any]], *,
                     if_match: str | Sequence[str] | None) -> MapRecord:
        """Rewrite a map's routes in one locked read-modify-write of the store.

        Writers on other threads, workers or replicas wait for the lock, then edit
        the version this one wrote: concurrent additions are never lost. With
        ``if_match`` the edit applies to that version (or one of those versions) only
        (:class:`MapChanged`).
        """
        if map_id in self.bundled:
            raise MapReadOnly(map_id)

        def change(row: StoredMap) -> tuple[str, str]:
            wanted = (if_match,) if isinstance(if_match, str) else if_match
            if wanted is not None and row.etag not in wanted:
                raise MapChanged(map_id, row.etag, " or ".join(repr(w) for w in wanted))
            doc = self._parsed(row).map.model_dump(exclude_none=True)
            held = doc.pop("routes", [])
            routes = edit(held)
            try:
                navmap, _, _ = validated({**doc, "routes": list(routes)} if routes else doc)
            except MapInvalid as exc:  # the stored routes passed: locate in the request's list
                raise MapInvalid([_in_request(p, len(held)) for p in exc.problems]) from None
            return canonical(navmap)

        return self._parsed(self.store.update(map_id, change))

    def refine(self, map_id: str, new_id: str | None = None, *, from_layout: bool = False
               ) -> tuple[MapRecord, Sequence[str]]:
        """Store the fine-grained map that ``map_id``'s driven routes (and, ``from_layout``,
        its x/y layout) describe, as ``new_id`` (``<map_id>-fine`` without it), and say
        what it could not keep; raise MapInvalid (no routes, routes that contradict, a
        layout without routes in it) or MapExists, changing nothing."""
        source = self.get(map_id).map
        refined = refine_layout(source) if from_layout else refine_map(source)
        return self.create({**refined.map.model_dump(exclude_none=True),
                            "id": new_id or f"{map_id}-fine"}), refined.notes()

    def delete(self, map_id: str) -> None:
        if map_id in self.bundled:
            raise MapReadOnly(map_id)
        self.store.delete(map_id)
        with self._lock:
            self._cache.pop(map_id, None)

    def close(self) -> None:
        self.store.close()
