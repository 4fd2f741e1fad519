"""``refine_map``: a place-level map and its driven routes in, the fine-grained map out.

>>> from app.maps.schema import NavMap
>>> m = NavMap.model_validate({"id": "demo", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"},
...     {"id": "R-1", "type": "room"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
...               {"source": "C-1", "behavior": "cf", "target": "C-1"},
...               {"source": "C-1", "behavior": "iol", "target": "R-1"}],
...     "routes": [{"plan": "O-1 oor C-1 cf C-1 cf C-1 iol R-1"}]})
>>> fine = refine_map(m).map
>>> [n.id for n in fine.nodes if n.place == "C-1"][:4]
['C-1@0:W', 'C-1@0:E', 'C-1@1:W', 'C-1@1:E']
>>> [f"{e.source} {e.behavior} {e.target}" for e in fine.edges if e.source == "O-1"]
['O-1 ool C-1@0:W', 'O-1 oor C-1@0:E']
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from app.maps.schema import OPEN_TYPES, Landmark, NavMap, Node
from app.maps.validate import MapInvalid, validate_map
from app.refine.edges import FineEdges, fine_edges
from app.refine.errors import NoRoutes, NotPlaceLevel
from app.refine.groups import Group, groups
from app.refine.layout import layout
from app.refine.routes import Attachment, read_routes
from app.refine.solve import Geometry, solve

__all__ = ["Refined", "refine_map"]


@dataclass(frozen=True)
class Refined:
    """The fine-grained map and what went into it."""

    map: NavMap
    routes: int
    corridors: int
    groups: int
    rooms: int
    left_out: tuple[str, ...]  # places of the input that no route touches
    loop_marks: int = 0  # landmarks on the input's cf loops left out: no position holds them

    def notes(self) -> list[str]:
        """What the fine map could not keep of the input's landmarks, for its warnings."""
        n = self.loop_marks
        return [f"{n} landmark{'s' if n > 1 else ''} on corridor loops (cf) left out: a loop "
                "says no position along its corridor; give them x/y and refine from the "
                "map's layout, or mark them on the edge into or out of the room they stand by"
                ] if n else []

    def summary(self) -> str:
        split = self.groups - self.corridors
        parts = f" ({split} split by unlinked doors)" if split else ""
        left = f"; {len(self.left_out)} places no route touches left out" \
            if self.left_out else ""
        notes = "".join(f"; {n}" for n in self.notes())
        return (f"{len(self.map.nodes)} nodes, {len(self.map.edges)} edges from {self.routes} "
                f"routes: {self.corridors} corridors as {self.groups} groups{parts}, "
                f"{self.rooms} rooms{left}{notes}")


def _check(navmap: NavMap) -> None:
    if not navmap.routes:
        raise NoRoutes(navmap.id)
    for node in navmap.nodes:
        if node.place is not None and node.place != node.id:
            raise NotPlaceLevel(navmap.id, node.id)
    report = validate_map(navmap.model_dump(exclude_none=True))
    if not report.ok:
        raise MapInvalid(report.errors)


def _corridor_nodes(group: Group, source: Node, xy: dict[str, tuple[float, float]]
                    ) -> list[Node]:
    out = []
    for i in range(group.length):
        p = group.high - i if group.reversed else group.low + i
        for sign in sorted((0, 1), key=lambda s: -group.heading(s)):  # W or S first
            nid = group.node(p, sign)
            out.append(Node(id=nid, type=source.type, place=group.corridor,
                            x=xy[nid][0], y=xy[nid][1]))
    return out


def _nodes(navmap: NavMap, g: Geometry, by_att: dict[Attachment, Group], rooms: list[str]
           ) -> list[Node]:
    index = navmap.node_index()
    xy = layout(g, by_att, rooms)
    out = []
    for group in sorted(set(by_att.values()), key=lambda gr: gr.name):
        out.extend(_corridor_nodes(group, index[group.corridor], xy))
    for room in rooms:
        src = index[room]
        out.append(Node(id=room, type=src.type, name=src.name, x=xy[room][0], y=xy[room][1]))
    return out


def _order(nodes: Iterable[Node]) -> dict[str, tuple[str, int]]:
    """Sort keys: rooms and groups by id, then each group's nodes in their listed order."""
    return {n.id: (n.id.split("@")[0], i) for i, n in enumerate(nodes)}


def _edge_docs(navmap: NavMap, fine: FineEdges, nodes: list[Node]) -> list[dict[str, Any]]:
    place = {n.id: n.place_id for n in nodes}
    marks: dict[tuple[str, str, str], list[Landmark]] = {
        (e.source, e.behavior, e.target): list(e.landmarks)
        for e in navmap.edges if e.behavior != "cf"}  # a cf loop's marks have no one step
    key = _order(nodes)
    out = []
    for s, b, t in sorted(fine.triples(), key=lambda e: (key[e[0]], e[1], key[e[2]])):
        lms = marks.get((place[s], b, place[t]), [])
        out.append({"source": s, "behavior": b, "target": t,
                    "landmarks": [lm.model_dump(exclude_none=True) for lm in lms]})
    return out


def refine_map(navmap: NavMap) -> Refined:
    """The fine-grained map that ``navmap``'s routes describe, without routes.

    Raises :class:`~app.refine.errors.NoRoutes` without routes,
    :class:`~app.refine.errors.RouteConflict` naming the routes that contradict, and
    :class:`~app.maps.validate.MapInvalid` for a map that fails validation.
    """
    _check(navmap)
    open_places = {n.id for n in navmap.nodes if n.type in OPEN_TYPES}
    facts = read_routes([r.plan for r in navmap.routes or ()], open_places=open_places)
    g = solve(facts, {run.corridor for run in facts.runs})
    by_att = groups(g)
    fine = fine_edges(g, by_att)
    rooms = sorted(set(facts.rooms) | set(g.doors))
    nodes = _nodes(navmap, g, by_att, rooms)
    doc = {"id": navmap.id, "nodes": [n.model_dump(exclude_none=True) for n in nodes],
           "edges": _edge_docs(navmap, fine, nodes)}
    report = validate_map(doc)
    if not report.ok or report.map is None:
        raise MapInvalid(report.errors)
    used = {n.place_id for n in nodes}
    left_out = tuple(sorted(n.id for n in navmap.nodes if n.id not in used))
    corridors = {gr.corridor for gr in by_att.values()}
    loop_marks = sum(len(e.landmarks) for e in navmap.edges
                     if e.behavior == "cf" and e.source == e.target)
    return Refined(report.map, len(navmap.routes or ()), len(corridors),
                   len(set(by_att.values())), len(rooms), left_out, loop_marks)
