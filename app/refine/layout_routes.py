"""The routes a place-level map's x/y layout implies, for refining a map no robot has driven.

A floor plan with coordinates says what driven routes say: how many door positions
lie between two doors. Each corridor is a straight line through its node, east-west
or north-south, whichever keeps its doors at the steadiest distance from it (then:
spreads them more along it). Every door (the
room's x or y along that line) and every junction (where the line meets the other
corridor's, or halfway to a corridor in line with it) is an *attachment*; attachments
at most :data:`SAME_POSITION` apart share a position, so doors facing each other
share one. The routes are then:

- along each corridor, from each door to the next one (``cf`` steps: the positions
  between them);
- through each turn of the map, from the corridor's door nearest the junction to the
  first door past it on the other corridor;
- every ``oio`` edge as it is.

:func:`app.refine.refine_map` solves them like driven routes, so a layout that
contradicts the map's own edges is a :class:`LayoutError` naming the edge, or a
:class:`~app.refine.errors.RouteConflict` naming the routes.

>>> from app.maps.schema import NavMap
>>> doc = {"id": "m", "nodes": [
...     {"id": "C-1", "type": "corridor", "x": 5, "y": 0},
...     {"id": "O-1", "type": "office", "x": 0, "y": 2},
...     {"id": "O-2", "type": "office", "x": 6, "y": -2}],
...     "edges": [{"source": "C-1", "behavior": "cf", "target": "C-1"}] + [
...     {"source": r, "behavior": b, "target": "C-1"} for r in ("O-1", "O-2")
...     for b in ("oor", "ool")] + [{"source": "C-1", "behavior": b, "target": r}
...     for r in ("O-1", "O-2") for b in ("ior", "iol")]}
>>> layout_routes(NavMap.model_validate(doc))
['O-1 ool C-1 cf C-1 ior O-2']
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from app.maps.runs import CF
from app.maps.schema import NavMap, Node
from app.maps.validate import MapInvalid, Problem
from app.refine.solve import TURN_ANGLE

__all__ = ["SAME_POSITION", "LayoutError", "Line", "corridor_coordinates", "layout_routes"]

SAME_POSITION = 1.0  # attachments at most this far apart along a corridor share a position
VECTOR = ((1, 0), (0, 1), (-1, 0), (0, -1))  # compass E, N, W, S as x/y steps
EXITS, ENTRIES = ("ool", "oor"), ("iol", "ior")  # index 0 turns or lies left, 1 right


class LayoutError(MapInvalid):
    """The map's x/y cannot give routes: a node without coordinates, or an edge the
    layout contradicts."""

    def __init__(self, map_id: str, location: str, message: str):
        super().__init__([Problem(location, f"map {map_id!r}: {message}")])


@dataclass(frozen=True)
class Line:
    """A corridor as the layout draws it: its axis (0 E-W, 1 N-S) through ``at``."""

    corridor: str
    axis: int
    at: tuple[float, float]

    def along(self, xy: tuple[float, float]) -> float:
        return xy[self.axis]

    def offset(self, xy: tuple[float, float]) -> float:
        """How far left of the line ``xy`` lies, heading E or N (negative: right)."""
        off = xy[1 - self.axis] - self.at[1 - self.axis]
        return off if self.axis == 0 else -off

    def side(self, xy: tuple[float, float]) -> int:
        """+1 north of an E-W line or west of a N-S one (left heading E or N), else -1."""
        off = xy[1 - self.axis] - self.at[1 - self.axis]
        return (1 if off > 0 else -1) * (1 if self.axis == 0 else -1)


def _xy(navmap: NavMap, node: Node) -> tuple[float, float]:
    if node.x is None or node.y is None:
        raise LayoutError(navmap.id, f"nodes.{node.id}", f"node {node.id!r} has no x/y: "
                          "refining from the layout needs every node's coordinates")
    return float(node.x), float(node.y)


def _spread(values: list[float]) -> float:
    return max(values) - min(values)


def _fit(axis: int, at: tuple[float, float], pts: list[tuple[float, float]]
         ) -> tuple[float, float, float]:
    """How badly a line of ``axis`` through ``at`` fits its doors ``pts`` (lower is better):
    doors stand at one distance from their corridor, so first the spread of those
    distances, then the spread along the line (more is better), then how far the doors
    lie along it (a lone door stands beside the line, not on it)."""
    across = [abs(p[1 - axis] - at[1 - axis]) for p in pts]
    along = [p[axis] for p in pts]
    return (_spread(across), -_spread(along), -min(across))


def _lines(navmap: NavMap, halls: set[str], doors: dict[str, list[str]]) -> dict[str, Line]:
    nodes = navmap.node_index()
    out = {}
    for c in sorted(halls):
        at = _xy(navmap, nodes[c])
        pts = [_xy(navmap, nodes[r]) for r in doors.get(c, ())]
        if not pts:
            raise LayoutError(navmap.id, f"nodes.{c}", f"corridor {c!r} has no doors: the "
                              "layout gives no route along it")
        out[c] = Line(c, min((0, 1), key=lambda axis: _fit(axis, at, pts)), at)
    return out


def _junction(a: Line, b: Line) -> float:
    """Where ``b`` meets ``a``, along ``a``: the crossing, or halfway for lines in line."""
    return b.at[a.axis] if a.axis != b.axis else (a.at[a.axis] + b.at[a.axis]) / 2


def _positions(values: Iterable[float]) -> dict[float, int]:
    """Each coordinate's position index: sorted, a gap of at most SAME_POSITION joins them."""
    out: dict[float, int] = {}
    last, index = None, -1
    for v in sorted(set(values)):
        if last is None or v - last > SAME_POSITION:
            index += 1
        out[v], last = index, v
    return out


@dataclass
class _Corridor:
    line: Line
    doors: dict[str, float]  # room -> coordinate along the line
    sides: dict[str, int]  # room -> +1 left of the axis's heading, -1 right
    junctions: dict[str, float]  # other corridor -> coordinate along the line
    position: dict[float, int]

    def at(self, coordinate: float) -> int:
        return self.position[coordinate]

    def by_position(self) -> list[tuple[int, str]]:
        return sorted((self.at(v), r) for r, v in self.doors.items())


def _corridors(navmap: NavMap) -> dict[str, _Corridor]:
    nodes = navmap.node_index()
    halls = {e.source for e in navmap.edges if e.behavior == CF and e.source == e.target}
    doors: dict[str, list[str]] = {}
    for e in navmap.edges:
        if e.behavior in EXITS and e.target in halls and e.source not in doors.get(e.target, []):
            doors.setdefault(e.target, []).append(e.source)
    lines = _lines(navmap, halls, doors)
    out = {}
    for c, line in lines.items():
        coords = {r: line.along(_xy(navmap, nodes[r])) for r in doors[c]}
        sides = {r: line.side(_xy(navmap, nodes[r])) for r in doors[c]}
        turns = {e.target: _junction(line, lines[e.target]) for e in navmap.edges
                 if e.source == c and e.target in lines and e.target != c}
        out[c] = _Corridor(line, coords, sides, turns,
                           _positions([*coords.values(), *turns.values()]))
    return out


def corridor_coordinates(navmap: NavMap) -> dict[str, tuple[Line, dict[str, float]]]:
    """Each corridor's line, with the coordinate along it of each of its doors (by room)
    and junctions (by the other corridor)."""
    return {c: (cor.line, {**cor.doors, **cor.junctions})
            for c, cor in _corridors(navmap).items()}


def _leg(c: _Corridor, heading: int, room: str) -> tuple[str, str]:
    """The exit from ``room`` that heads ``heading`` (+1 along the axis, -1 against it),
    and the entry into it so heading: a room on the robot's left is left both ways."""
    side = 0 if c.sides[room] * heading > 0 else 1
    return EXITS[side], ENTRIES[side]


def _run(hall: str, steps: int) -> list[str]:
    return [CF, hall] * steps


class _Routes:
    """The routes of one map, built from its corridors and checked against its edges."""

    def __init__(self, navmap: NavMap):
        self.map = navmap
        self.edges = {(e.source, e.behavior, e.target) for e in navmap.edges}
        self.cs = _corridors(navmap)

    def _missing(self, *steps: tuple[str, str, str]) -> str | None:
        return next((" ".join(s) for s in steps if s not in self.edges), None)

    def walk(self, c: _Corridor, a: str, b: str) -> str:
        """Door ``a`` to the next door ``b`` along one corridor, either way the map's exits
        and entries allow."""
        hall, pa, pb = c.line.corridor, c.at(c.doors[a]), c.at(c.doors[b])
        missing = None
        for x, y in ((a, b), (b, a)):
            heading = 1 if c.at(c.doors[y]) >= c.at(c.doors[x]) else -1
            out, into = _leg(c, heading, x)[0], _leg(c, heading, y)[1]
            missing = self._missing((x, out, hall), (hall, into, y))
            if missing is None:
                return " ".join([x, out, hall, *_run(hall, abs(pb - pa)), into, y])
        raise LayoutError(self.map.id, "edges", f"the layout puts {b!r} {abs(pb - pa)} "
                          f"positions from {a!r} along {hall!r}, and the map has no edge "
                          f"'{missing}' to walk it")

    def turn(self, hall: str, behavior: str, other: str) -> str:
        """Through ``hall behavior other``: from the door of ``hall`` nearest the junction
        (not at it) whose way through the turn reaches a door of ``other``, to the first
        door at or past the junction there."""
        c, d = self.cs[hall], self.cs[other]
        pj, where = c.at(c.junctions[other]), f"'{hall} {behavior} {other}'"
        qj = d.at(d.junctions.get(hall, _junction(d.line, c.line)))
        for steps, room, p in sorted((abs(p - pj), r, p) for p, r in c.by_position() if p != pj):
            heading = 1 if pj > p else -1
            out = _leg(c, heading, room)[0]
            turned = (c.line.axis + (0 if heading > 0 else 2) + TURN_ANGLE[behavior]) % 4
            if (room, out, hall) not in self.edges:
                continue
            if turned % 2 != d.line.axis:
                raise LayoutError(self.map.id, "edges", f"{where}: the layout draws {other!r} "
                                  + ("in line with" if TURN_ANGLE[behavior] % 2 else "across")
                                  + f" {hall!r}, which this turn does not fit")
            on = 1 if turned == d.line.axis else -1
            past = sorted((abs(q - qj), r) for q, r in d.by_position() if (q - qj) * on >= 0
                          and (other, _leg(d, on, r)[1], r) in self.edges)
            if past:
                more, target = past[0]
                return " ".join([room, out, hall, *_run(hall, steps), behavior, other,
                                 *_run(other, more), _leg(d, on, target)[1], target])
        raise LayoutError(self.map.id, "edges", f"{where}: no door of {hall!r} leads through "
                          f"it to a door of {other!r} in this layout")


def layout_routes(navmap: NavMap) -> list[str]:
    """The plans the layout implies (see the module's docstring), in a fixed order."""
    routes = _Routes(navmap)
    plans = []
    for c in routes.cs.values():
        ordered = [r for _, r in c.by_position()]
        plans += [routes.walk(c, a, b) for a, b in zip(ordered, ordered[1:], strict=False)]
    for e in navmap.edges:
        if e.source in routes.cs and e.target in routes.cs and e.source != e.target:
            plans.append(routes.turn(e.source, e.behavior, e.target))
        elif e.behavior == "oio":
            plans.append(f"{e.source} oio {e.target}")
    return plans
