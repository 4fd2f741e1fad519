"""The edges of a refined map, each (node, behavior) with at most one target.

- ``cf`` moves one position along the heading, on both headings of every group;
- each door joins its room to both headings at its position: ``ool``/``oor`` out of
  the room, ``iol``/``ior`` into it;
- turns are those the routes drive, each with its mirror driven back (``lt`` back is
  ``rt`` from the opposite heading, ``sp`` and ``chs`` back are themselves);
- ``oio`` both ways between every two doors that face each other (same position,
  opposite sides), and between two rooms a route crosses between.

Two targets for one (node, behavior) mean the routes put two doors, or two junctions,
at one place: :class:`~app.refine.errors.RouteConflict` names the routes that did.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from app.refine.constraints import Reason
from app.refine.errors import RouteConflict
from app.refine.groups import Group
from app.refine.routes import Attachment
from app.refine.solve import FLIP, MIRROR, Geometry

__all__ = ["Anchor", "FineEdges", "fine_edges"]


@dataclass(frozen=True)
class Anchor:
    """Where an edge comes from: the attachment and sign it stands on, and why."""

    place: Attachment
    sign: tuple[str, object, object]
    reasons: tuple[Reason, ...]


@dataclass
class FineEdges:
    """Edges by (source, behavior): the target and what put it there."""

    geometry: Geometry
    out: dict[tuple[str, str], tuple[str, Anchor | None]] = field(default_factory=dict)

    def add(self, source: str, behavior: str, target: str, anchor: Anchor | None) -> None:
        key = (source, behavior)
        held = self.out.get(key)
        if held is None:
            self.out[key] = (target, anchor)
            return
        if held[0] != target:
            raise RouteConflict(f"'{behavior}' from {source} would lead to both {held[0]} "
                                f"and {target}", self._why(held[1], anchor))

    def _why(self, a: Anchor | None, b: Anchor | None) -> list[Reason]:
        if a is None or b is None:
            return [*(a.reasons if a else ()), *(b.reasons if b else ())]
        g = self.geometry
        return [*a.reasons, *g.places.explain(a.place, b.place),
                *g.signs.explain(a.sign, b.sign), *b.reasons]

    def triples(self) -> list[tuple[str, str, str]]:
        return [(s, b, t) for (s, b), (t, _) in self.out.items()]


def _corridor_edges(edges: FineEdges, group: Group) -> None:
    for p in group.positions():
        for sign in (0, 1):
            nxt = p + 1 - 2 * sign
            if group.low <= nxt <= group.high:
                edges.add(group.node(p, sign), "cf", group.node(nxt, sign), None)


def _door_edges(edges: FineEdges, groups: dict[Attachment, Group]) -> None:
    g = edges.geometry
    for room, door in sorted(g.doors.items()):
        group, p, side = groups[door], g.position(door), g.sign(door)
        anchor = Anchor(door, door, _first(g, door))
        for behavior, flip in FLIP.items():
            node = group.node(p, side ^ flip)
            if behavior.startswith("oo"):
                edges.add(room, behavior, node, anchor)
            else:
                edges.add(node, behavior, room, anchor)


def _turn_edges(edges: FineEdges, groups: dict[Attachment, Group]) -> None:
    g = edges.geometry
    for t in g.facts.turns:
        here: Attachment = ("junction", t.source, t.target)
        there: Attachment = ("junction", t.target, t.source)
        a, b = g.sign(t.before), g.sign(t.after)
        src, dst = groups[here], groups[there]
        pa, pb = g.position(here), g.position(there)
        edges.add(src.node(pa, a), t.behavior, dst.node(pb, b),
                  Anchor(here, t.before, (t.reason(),)))
        edges.add(dst.node(pb, 1 - b), MIRROR[t.behavior], src.node(pa, 1 - a),
                  Anchor(there, t.after, (t.reason(),)))


def _opposite_edges(edges: FineEdges, groups: dict[Attachment, Group]) -> None:
    """``oio`` between every two doors that face each other, and those the routes drive
    between rooms that no route gives a door."""
    g = edges.geometry
    facing: dict[tuple[str, int], list[str]] = {}
    for room, door in sorted(g.doors.items()):
        facing.setdefault((groups[door].name, g.position(door)), []).append(room)
    for rooms in facing.values():
        for room in rooms:
            door = g.doors[room]
            for other in rooms:
                if g.sign(g.doors[other]) != g.sign(door):
                    edges.add(room, "oio", other, Anchor(door, door, _first(g, door)))
    for o in g.facts.opposite:
        for room, other in ((o.room, o.other), (o.other, o.room)):
            held = g.doors.get(room)
            anchor = Anchor(held, held, (o.reason(),)) if held is not None else None
            edges.add(room, "oio", other, anchor)


def _first(g: Geometry, door: Attachment) -> tuple[Reason, ...]:
    use = g.first_use.get(door)
    return (use.reason(),) if use else ()


def fine_edges(g: Geometry, groups: dict[Attachment, Group]) -> FineEdges:
    """Every edge of the refined map; :class:`RouteConflict` where one would branch."""
    edges = FineEdges(g)
    for group in dict.fromkeys(groups.values()):
        _corridor_edges(edges, group)
    _door_edges(edges, groups)
    _turn_edges(edges, groups)
    _opposite_edges(edges, groups)
    return edges
