"""Refining a place-level map into a fine-grained one, from the routes driven on it.

The routes' cf counts, door sides and turns are solved as constraints: every corridor
becomes a straight axis of integer positions, every door a position and a side, every
junction a point. :func:`refine_map` returns the map in the conventions of the
dataset's ``maps-fine/`` (see ``docs/maps.md``).
"""

from app.refine.build import Refined, refine_map
from app.refine.errors import NoRoutes, NotPlaceLevel, RouteConflict

__all__ = ["NoRoutes", "NotPlaceLevel", "Refined", "RouteConflict", "refine_map"]
