"""Drawing coordinates of a refined map, in corridor steps.

Corridors are laid out through their junctions, from the first group (output position 0
at the origin); each heading is a lane beside the axis, on the robot's right, and each
room sits half a step beside its door. Corridor sets that no junction joins are placed
side by side, two steps apart; rooms without a door sit in a row below. The figures
are for drawing, not for measuring: a hall crossing is drawn as a single point.

>>> point((1.0, 2.0), 1, 3), lane(0), lane(1)
((1.0, 5.0), (0.0, -0.12), (0.12, 0.0))
"""

from __future__ import annotations

from collections import deque

from app.refine.groups import Group
from app.refine.routes import Attachment
from app.refine.solve import Geometry

__all__ = ["LANE", "ROOM_OFFSET", "lane", "layout", "point"]

LANE = 0.12
ROOM_OFFSET = 0.5
GAP = 2.0
UNIT = ((1, 0), (0, 1), (-1, 0), (0, -1))  # E N W S
XY = tuple[float, float]


def point(origin: XY, direction: int, steps: float) -> XY:
    dx, dy = UNIT[direction % 4]
    return (origin[0] + dx * steps, origin[1] + dy * steps)


def lane(heading: int) -> XY:
    """Offset of a heading's lane: a step's ``LANE`` to the robot's right."""
    return point((0.0, 0.0), heading - 1, LANE)


def _links(g: Geometry, groups: dict[Attachment, Group]
           ) -> dict[Group, list[tuple[int, Group, int]]]:
    """Junctions: (position on this group, other group, position on it)."""
    links: dict[Group, list[tuple[int, Group, int]]] = {gr: [] for gr in groups.values()}
    for t in g.facts.turns:
        here: Attachment = ("junction", t.source, t.target)
        there: Attachment = ("junction", t.target, t.source)
        a, b = groups[here], groups[there]
        links[a].append((g.position(here), b, g.position(there)))
        links[b].append((g.position(there), a, g.position(here)))
    return links


def _place_set(first: Group, links: dict[Group, list[tuple[int, Group, int]]]
               ) -> dict[Group, XY]:
    """Origins (solver position 0) of every group joined to ``first``."""
    start = first.high if first.reversed else first.low
    origins = {first: point((0.0, 0.0), first.axis, -start)}
    todo = deque([first])
    while todo:
        here = todo.popleft()
        for p, other, q in links[here]:
            if other not in origins:
                meet = point(origins[here], here.axis, p)
                origins[other] = point(meet, other.axis, -q)
                todo.append(other)
    return origins


def _extent(origins: dict[Group, XY]) -> tuple[float, float, float, float]:
    ends = [point(o, gr.axis, p) for gr, o in origins.items() for p in (gr.low, gr.high)]
    xs, ys = [e[0] for e in ends], [e[1] for e in ends]
    return min(xs), min(ys), max(xs), max(ys)


def _origins(groups: dict[Attachment, Group], links: dict[Group, list[tuple[int, Group, int]]]
             ) -> dict[Group, XY]:
    origins: dict[Group, XY] = {}
    right, bottom = 0.0, 0.0
    for group in sorted(set(groups.values()), key=lambda gr: gr.name):
        if group in origins:
            continue
        placed = _place_set(group, links)
        x0, y0, x1, _ = _extent(placed)
        if origins:
            shift = (right + GAP - x0, bottom - y0)
            placed = {gr: (o[0] + shift[0], o[1] + shift[1]) for gr, o in placed.items()}
            x1 += shift[0]
        else:
            bottom = y0
        right = x1
        origins.update(placed)
    return origins


def _rounded(xy: XY) -> XY:
    return (round(xy[0], 2) + 0.0, round(xy[1], 2) + 0.0)


def layout(g: Geometry, groups: dict[Attachment, Group], rooms: list[str]
           ) -> dict[str, XY]:
    """x and y of every node: corridor position nodes by id, and each room of ``rooms``."""
    origins = _origins(groups, _links(g, groups))
    out: dict[str, XY] = {}
    for group, origin in origins.items():
        for p in group.positions():
            centre = point(origin, group.axis, p)
            for sign in (0, 1):
                dx, dy = lane(group.heading(sign))
                out[group.node(p, sign)] = _rounded((centre[0] + dx, centre[1] + dy))
    low = min((xy[1] for xy in out.values()), default=0.0)
    left = min((xy[0] for xy in out.values()), default=0.0)
    row = 0
    for room in rooms:
        door = g.doors.get(room)
        if door is None:
            out[room] = _rounded((left + row, low - 1.5))
            row += 1
            continue
        group = groups[door]
        centre = point(origins[group], group.axis, g.position(door))
        normal = group.axis + 1 + 2 * g.sign(door)
        out[room] = _rounded(point(centre, normal, ROOM_OFFSET))
    return out
