"""Hashes of a map's content, computed once per map object.

Caches of graph encodings and of known corridor counts key by these, so a map
replaced under the same id, or given new driven routes, never hits a stale entry.
A map is frozen, so its hashes are kept per object (by identity, dropped when the
object is collected): planning on a cached map does not rehash its edges and
routes on every request. A copy with other routes (``model_copy``) is another
object and gets its own hashes.

>>> from app.maps.schema import NavMap, Route
>>> m = NavMap(id="m", nodes=[{"id": "C-0", "type": "corridor"}], edges=[])
>>> map_fingerprint(m) == map_fingerprint(NavMap.model_validate(m.model_dump()))
True
>>> driven = m.model_copy(update={"routes": [Route(plan="C-0")]})
>>> routes_fingerprint(m), routes_fingerprint(driven) != 0
(0, True)
"""

from __future__ import annotations

import hashlib
import threading
import weakref
from collections.abc import Callable
from typing import TypeVar

from app.maps.schema import NavMap

__all__ = ["content_fingerprint", "map_fingerprint", "per_object", "routes_fingerprint"]

T = TypeVar("T")


def per_object(compute: Callable[[NavMap], T]) -> Callable[[NavMap], T]:
    """``compute(navmap)`` once per live map object."""
    cache: dict[int, T] = {}
    lock = threading.Lock()

    def cached(navmap: NavMap) -> T:
        key = id(navmap)
        with lock:
            if key in cache:
                return cache[key]
        value = compute(navmap)
        with lock:
            if key not in cache:
                cache[key] = value
                # runs as the object dies, before its id can be given to another
                weakref.finalize(navmap, cache.pop, key, None)
        return value

    cached.__doc__ = compute.__doc__
    cached.__name__ = compute.__name__
    return cached


@per_object
def map_fingerprint(navmap: NavMap) -> tuple[str, int]:
    """Id plus a hash of the nodes, edges and driven routes."""
    edges = tuple((e.source, e.attr_token(), e.target) for e in navmap.edges)
    nodes = tuple(n.id for n in navmap.nodes)
    routes = tuple(r.plan for r in navmap.routes or ())
    return navmap.id, hash((nodes, edges, routes))


@per_object
def routes_fingerprint(navmap: NavMap) -> int:
    """A hash of the map's driven routes (0 for none)."""
    return hash(tuple(r.plan for r in navmap.routes)) if navmap.routes else 0


@per_object
def content_fingerprint(navmap: NavMap) -> str:
    """A digest of everything the map holds, layout and attributes included (what a map
    derived from its coordinates, such as a layout twin, depends on)."""
    return hashlib.blake2b(navmap.model_dump_json().encode(), digest_size=16).hexdigest()
