"""Refining from a layout, and turning a fine map to face the way that layout does.

The solver lays a refined map out in a frame of its own: its first corridor runs east,
and either end of it may come first. A map refined from its x/y layout
(:func:`refine_layout`) is turned by the quarter turns that bring its rooms closest to
where the layout draws them, so that its drawing and the place-level map's agree.
Turning renames the position nodes, whose numbers grow east or north and whose
headings are compass directions; behaviors are unchanged, since a turn keeps left and
right.

>>> from app.maps.schema import NavMap
>>> m = NavMap.model_validate({"id": "m", "nodes": [
...     {"id": "C-1@0:E", "type": "corridor", "place": "C-1", "x": 0, "y": 0},
...     {"id": "C-1@1:E", "type": "corridor", "place": "C-1", "x": 1, "y": 0}],
...     "edges": [{"source": "C-1@0:E", "behavior": "cf", "target": "C-1@1:E"}]})
>>> [f"{e.source} {e.behavior} {e.target}" for e in turned(m, 2).edges]
['C-1@1:W cf C-1@0:W']
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import replace

from app.maps.schema import NavMap, Route
from app.refine.build import Refined, refine_map
from app.refine.groups import COMPASS, POSITION
from app.refine.layout_marks import place_loop_marks
from app.refine.layout_routes import LayoutError, layout_routes

__all__ = ["POSITION", "refine_layout", "turned"]


def _turn_xy(x: float, y: float, quarter_turns: int) -> tuple[float, float]:
    for _ in range(quarter_turns % 4):
        x, y = -y, x
    return x, y


def turned(navmap: NavMap, quarter_turns: int) -> NavMap:
    """The fine map turned by quarter turns to the left: x/y turned about the origin and
    moved back to where the map's lowest x and y were, positions renumbered so that
    they still grow east or north, headings turned."""
    k = quarter_turns % 4
    length: dict[str, int] = defaultdict(int)
    for n in navmap.nodes:
        if m := POSITION.match(n.id):
            length[m["group"]] = max(length[m["group"]], int(m["pos"]) + 1)

    def rename(node_id: str) -> str:
        m = POSITION.match(node_id)
        if not m:
            return node_id
        pos, grows = int(m["pos"]), (0 if m["heading"] in "EW" else 1) + k
        if grows % 4 >= 2:  # the way numbers grew now points west or south
            pos = length[m["group"]] - 1 - pos
        return f"{m['group']}@{pos}:{COMPASS[(COMPASS.index(m['heading']) + k) % 4]}"

    doc = navmap.model_dump(exclude_none=True)
    placed = [n for n in doc["nodes"] if "x" in n and "y" in n]
    xy = {n["id"]: _turn_xy(n["x"], n["y"], k) for n in placed}
    if placed:
        lows = [min(n[c] for n in placed) for c in ("x", "y")]
        shift = [lows[i] - min(p[i] for p in xy.values()) for i in (0, 1)]
        for n in placed:
            n["x"], n["y"] = (round(xy[n["id"]][i] + shift[i], 2) + 0.0 for i in (0, 1))
    for n in doc["nodes"]:
        n["id"] = rename(n["id"])
    for e in doc["edges"]:
        e["source"], e["target"] = rename(e["source"]), rename(e["target"])
    return NavMap.model_validate(doc)


def _agreement(fine: NavMap, place_level: NavMap, quarter_turns: int) -> float:
    """How well the rooms' x/y, turned, line up with the layout's (a sum of dot products
    about each set's mean)."""
    a = {n.id: _turn_xy(n.x, n.y, quarter_turns) for n in fine.nodes
         if n.place is None and n.x is not None and n.y is not None}
    b = {n.id: (n.x, n.y) for n in place_level.nodes if n.id in a and n.x is not None
         and n.y is not None}
    if not b:
        return 0.0
    ma = [sum(a[r][i] for r in b) / len(b) for i in (0, 1)]
    mb = [sum(b[r][i] for r in b) / len(b) for i in (0, 1)]
    return sum((a[r][i] - ma[i]) * (b[r][i] - mb[i]) for r in b for i in (0, 1))


def refine_layout(navmap: NavMap) -> Refined:
    """The fine map that ``navmap``'s x/y layout and driven routes describe, facing the
    way the layout does, with its corridor loops' landmarks that carry x/y marked where
    they stand (:mod:`app.refine.layout_marks`). Raises what
    :func:`~app.refine.refine_map` raises, and
    :class:`~app.refine.layout_routes.LayoutError` for a layout without routes in it."""
    plans = layout_routes(navmap)
    own = list(navmap.routes or ())
    if not plans and not own:
        raise LayoutError(navmap.id, "edges", "its layout gives no route to solve (no "
                          "corridor has two doors along it, and no edge joins two corridors "
                          "or two rooms), and it has no driven routes")
    routes = own + [Route(plan=p) for p in plans]
    refined = refine_map(navmap.model_copy(update={"routes": routes}))
    best = max(range(4), key=lambda k: _agreement(refined.map, navmap, k))
    fine, left_out = place_loop_marks(turned(refined.map, best), navmap)
    return replace(refined, map=fine, loop_marks=left_out)
