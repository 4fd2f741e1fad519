"""Landmarks a layout places: a corridor loop's landmarks with x/y, marked on its fine map.

On a place-level map a corridor is one node, and its ``cf`` loop cannot say where along
the corridor a landmark stands. A map drawn to scale can: a loop's landmark with ``x``
and ``y`` stands at that point's coordinate along the corridor's line
(:class:`~app.refine.layout_routes.Line`), on the side of the line the point lies.
:func:`place_loop_marks` marks each such landmark on the fine map the layout refines
into, where an author of that fine map would:

- between two positions: on the corridor step between them, in both headings, each with
  the side it lies on as that heading sees it;
- at a position (within half of ``SAME_POSITION`` of the coordinate of its doors and
  junctions) where a door opens on its side: on the edges into that room;
- at a position where none does, or past the corridor's last one: on the steps that
  arrive at that position.

A landmark on the line itself keeps the side it gives in both headings, as a loop's
marks do. A position's coordinate is that of its doors and junctions, and a position
that has none lies evenly between its neighbours.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any, Literal

from app.maps.schema import Landmark, NavMap
from app.refine.groups import POSITION
from app.refine.layout_routes import SAME_POSITION, Line, corridor_coordinates

__all__ = ["place_loop_marks"]

ALONG = frozenset("EN")  # headings along a line's axis: its coordinate grows
ENTRIES = ("iol", "ior")
Spot = tuple[str, frozenset[int]]  # a group, and the position (one) or step (two) in it


def _position(node_id: str) -> tuple[str, int, str] | None:
    """``C-1@3:E`` -> ("C-1", 3, "E")."""
    m = POSITION.match(node_id)
    return (m["group"], int(m["pos"]), m["heading"]) if m else None


class _Corridor:
    """One corridor of the fine map, with its positions' coordinates along its line."""

    def __init__(self, fine: NavMap, corridor: str, coords: dict[str, float]):
        place = {n.id: n.place_id for n in fine.nodes}
        self.edges = [e for e in fine.edges
                      if place.get(e.source) == corridor or place.get(e.target) == corridor]
        seen: dict[tuple[str, int], list[float]] = defaultdict(list)
        for e in self.edges:
            for here, other in ((e.source, e.target), (e.target, e.source)):
                pos = _position(here)
                if pos and place.get(here) == corridor and place.get(other) in coords:
                    seen[pos[:2]].append(coords[place[other]])
        # (coordinate, group, index), in order along the line
        self.positions = sorted((sum(v) / len(v), g, i) for (g, i), v in seen.items())

    def where(self, along: float) -> Spot | None:
        """The position ``along`` stands at, or the step it lies on; None where it lies
        between two groups."""
        if not self.positions:
            return None
        near = min(self.positions, key=lambda p: abs(p[0] - along))
        below = [p for p in self.positions if p[0] < along]
        above = [p for p in self.positions if p[0] > along]
        if abs(near[0] - along) <= SAME_POSITION / 2 or not below or not above:
            return near[1], frozenset({near[2]})
        (c0, g0, i0), (c1, g1, i1) = below[-1], above[0]
        if g0 != g1 or i0 == i1:
            return None
        n, d = abs(i1 - i0), (1 if i1 > i0 else -1)
        k = min(int(n * (along - c0) / (c1 - c0)), n - 1)  # positions between: evenly
        return g0, frozenset({i0 + d * k, i0 + d * (k + 1)})


def _on(node_id: str, spot: Spot) -> bool:
    pos = _position(node_id)
    return pos is not None and pos[0] == spot[0] and pos[1] in spot[1]


def _side(sign: int, heading: str) -> Literal["left", "right"]:
    """The side a point at ``sign`` (+1 left heading E or N) lies on, heading so."""
    return "left" if (sign > 0) == (heading in ALONG) else "right"


def _targets(c: _Corridor, spot: Spot, sign: int, room_sign: dict[str, int]) -> list[Any]:
    """The edges of ``c`` a landmark at ``spot``, on side ``sign``, is marked on."""
    if len(spot[1]) == 2:
        return [e for e in c.edges
                if e.behavior == "cf" and _on(e.source, spot) and _on(e.target, spot)]
    doors = [e for e in c.edges if e.behavior in ENTRIES and _on(e.source, spot)
             and room_sign.get(e.target) == sign]
    return doors or [e for e in c.edges if e.behavior == "cf" and _on(e.target, spot)]


Mark = tuple[tuple[str, str, str], float, Landmark]  # edge, how far along its heading, mark


def _placed(c: _Corridor, line: Line, lm: Landmark, rooms: dict[str, int]) -> list[Mark]:
    """The marks one landmark with x/y makes on the edges of ``c``: none where it lies
    between two groups."""
    assert lm.xy is not None
    spot = c.where(line.along(lm.xy))
    offset = line.offset(lm.xy)
    sign = (1 if offset > 0 else -1) if offset else (1 if lm.side == "left" else -1)
    out = []
    for e in _targets(c, spot, sign, rooms) if spot else []:
        heading = (_position(e.source) or ("", 0, "E"))[2]
        side = _side(sign, heading) if offset else lm.side
        out.append(((e.source, e.behavior, e.target),
                    line.along(lm.xy) * (1 if heading in ALONG else -1),
                    Landmark(type=lm.type, side=side, count=lm.count)))
    return out


def place_loop_marks(fine: NavMap, navmap: NavMap) -> tuple[NavMap, int]:
    """``fine`` (the layout twin of ``navmap``, a place-level map drawn to scale) with the
    landmarks of ``navmap``'s ``cf`` loops that carry x/y marked where they stand; and how
    many loop landmarks it left out: those without x/y, or between two parts of a
    corridor that no route joins."""
    marks = [(e.source, lm) for e in navmap.edges if e.behavior == "cf"
             and e.source == e.target for lm in e.landmarks]
    placed = [(c, lm) for c, lm in marks if lm.xy is not None]
    if not placed:
        return fine, len(marks)
    lines = corridor_coordinates(navmap)
    xy = {n.id: (n.x, n.y) for n in navmap.nodes if n.x is not None and n.y is not None}
    corridors: dict[str, _Corridor] = {}
    added: dict[tuple[str, str, str], list[tuple[float, Landmark]]] = defaultdict(list)
    left_out = len(marks) - len(placed)
    for corridor, lm in placed:
        line, coords = lines[corridor]
        c = corridors.setdefault(corridor, _Corridor(fine, corridor, coords))
        made = _placed(c, line, lm, {r: line.side(xy[r]) for r in coords if r in xy})
        left_out += not made
        for edge, ahead, mark in made:
            added[edge].append((ahead, mark))
    doc = fine.model_dump(exclude_none=True)
    for e in doc["edges"]:
        more = sorted(added.get((e["source"], e["behavior"], e["target"]), ()),
                      key=lambda m: m[0])
        e["landmarks"] = e.get("landmarks", []) + [lm.model_dump(exclude_none=True)
                                                   for _, lm in more]
    return NavMap.model_validate(doc), left_out
