"""Why a map cannot be refined: it has no routes, or its routes contradict each other.

Both are :class:`~app.maps.validate.MapInvalid` (a :class:`~app.errors.MapError`), so the
CLI reports them in one line and the service answers 422 with one problem per route.

>>> err = RouteConflict("two doors at one place", [Reason(0, "1 cf step"), Reason(4, "lt")])
>>> str(err)
'routes contradict (two doors at one place): routes[0]: 1 cf step; routes[4]: lt'
>>> err.routes, [p.location for p in err.problems]
([0, 4], ['routes[0]', 'routes[4]'])
"""

from __future__ import annotations

from collections.abc import Sequence

from app.maps.validate import MapInvalid, Problem
from app.refine.constraints import Reason

__all__ = ["NoRoutes", "NotPlaceLevel", "RouteConflict"]


class NoRoutes(MapInvalid):
    """The map carries no driven routes, so nothing says where its doors are."""

    def __init__(self, map_id: str):
        super().__init__([Problem("routes", f"map {map_id!r} has no driven routes: refining "
                                  "solves the corridors from them")])


class NotPlaceLevel(MapInvalid):
    """The map is fine-grained already: its nodes name the places they lie in."""

    def __init__(self, map_id: str, node: str):
        super().__init__([Problem("nodes", f"map {map_id!r} is fine-grained already (node "
                                  f"{node!r} names its place); refine takes a place-level map")])


def _unique(reasons: Sequence[Reason]) -> list[Reason]:
    seen: set[Reason] = set()
    out = []
    for r in reasons:
        if r not in seen:
            seen.add(r)
            out.append(r)
    return out


class RouteConflict(MapInvalid):
    """Routes that no one corridor geometry satisfies. ``what`` is the constraint they
    break together; each problem names a route and what it says."""

    def __init__(self, what: str, reasons: Sequence[Reason], *,
                 headline: str = "routes contradict"):
        self.what = what
        self.reasons = _unique(reasons)
        self.routes = sorted({r.route for r in self.reasons})
        super().__init__([Problem(f"routes[{r.route}]", r.text) for r in self.reasons])
        shown = "; ".join(str(p) for p in self.problems[:20])
        more = f" (and {len(self.problems) - 20} more)" if len(self.problems) > 20 else ""
        self.args = (f"{headline} ({what}): {shown}{more}",)
