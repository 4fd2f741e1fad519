"""A fine-grained map drawn as a floor plan: bands, doors, landmarks, rooms, positions.

Each corridor is one band through its positions, labelled once with its place;
corridors that meet share a point, and a turn between two points that do not
coincide is a join between them. A hall crossing is a round mark. Every
position's headings are small dots on their lane, each a clickable node, and
rooms are labelled boxes with a short door line to each door.
"""

from __future__ import annotations

from collections import defaultdict

from app.drawing.drawing import (
    DOOR_INK,
    EDGE_INK,
    HALL_BEHAVIORS,
    HUB_STROKE,
    LANDMARK_INK,
    TYPE_COLORS,
)
from app.drawing.floorplan_layout import (
    DOOR_BEHAVIORS,
    LANDMARK_FONT,
    POSITION_ID,
    FloorPlan,
    landmark_name,
)
from app.drawing.geometry import Point, Rect, add, exit_point, length, lerp, normal, text_width
from app.drawing.layout import node_label
from app.drawing.shapes import Box, Dot, Label, Line, Polygon, Scene, Shape
from app.maps.schema import OPEN_TYPES, Edge, Landmark, NavMap

__all__ = ["BAND_EDGE", "BAND_FLOOR", "draw_floor_nodes", "draw_floor_plan", "label_rect"]

BAND_FLOOR = "#e7ebf0"
BAND_EDGE = "#c3ccd8"
HALL_FILL = TYPE_COLORS["hall"]
PLACE_INK = "#4d5a6b"
LABEL_SIZE = 11.0


def label_rect(label: Label) -> Rect:
    """The box a label covers (its text estimated by :func:`text_width`)."""
    w = text_width(label.text, label.size, bold=label.bold)
    shift = {"start": w / 2, "end": -w / 2}.get(label.anchor, 0.0)
    return Rect(label.x + shift, label.y, w + 2, label.size + 2)


def _hits(rect: Rect, others: list[Rect]) -> bool:
    return any(abs(r.x - rect.x) < (r.w + rect.w) / 2 and abs(r.y - rect.y) < (r.h + rect.h) / 2
               for r in others)


def _band(points: tuple[Point, ...], width: float) -> list[Shape]:
    if len(points) == 1:
        (x, y), = points
        return [Dot(x, y, width / 2 + 1, BAND_EDGE), Dot(x, y, width / 2, BAND_FLOOR)]
    return [Line(points, BAND_EDGE, width + 2), Line(points, BAND_FLOOR, width)]


def _band_rects(plan: FloorPlan, band: float) -> list[Rect]:
    """The boxes round every band segment (a place's name keeps off other bands)."""
    out = []
    for points in plan.corridors.values():
        for a, b in zip(points, points[1:] or points, strict=False):
            out.append(Rect((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, abs(b[0] - a[0]) + band,
                            abs(b[1] - a[1]) + band))
    return out


def _place_label(points: tuple[Point, ...], place: str, taken: list[Rect],
                 bands: list[Rect]) -> Label:
    """The place's name once, just past an end of its band where that is free (the route
    runs along the middle), else on the band between its two middle points."""
    w = text_width(place, 10.5, bold=True)
    spots: list[Point] = []
    if len(points) == 1:
        spots.append(add(points[0], (0.0, -1.0), 24.0))
    else:
        for end, before in ((points[0], points[1]), (points[-1], points[-2])):
            d = length(before, end) or 1.0
            u = ((end[0] - before[0]) / d, (end[1] - before[1]) / d)
            spots.append(add(end, u, 18.0 + abs(u[0]) * w / 2 + abs(u[1]) * 7))
        k = (len(points) - 1) // 2
        spots.append(lerp(points[k], points[k + 1], 0.5))
    labels = [Label(x, y, place, 10.5, PLACE_INK, bold=True, halo=True) for x, y in spots]
    label = next((lb for lb in labels[:-1] if not _hits(label_rect(lb), taken + bands)),
                 labels[-1])
    taken.append(label_rect(label))
    return label


def _fold(edges: list[Edge], plan: FloorPlan, p: Point) -> list[Landmark]:
    """Landmarks between two points as met leaving ``p``; the way back is mirrored onto it."""
    out: list[Landmark] = []
    for e in sorted(edges, key=lambda e: plan.points[e.source] != p):
        marks = list(e.landmarks)
        if plan.points[e.source] != p:
            marks = [lm.model_copy(update={"side": "left" if lm.side == "right" else "right"})
                     for lm in reversed(marks)]
        out += [lm for lm in marks if lm not in out]
    return out


def _landmarks(p: Point, q: Point, marks: list[Landmark], reach: float, taken: list[Rect]
               ) -> list[Shape]:
    """A diamond per landmark along ``p → q`` on its side; the name beside it where free."""
    out: list[Shape] = []
    n = normal(p, q)
    for k, lm in enumerate(marks):
        at = lerp(p, q, (k + 1) / (len(marks) + 1))
        side = 1.0 if lm.side == "right" else -1.0
        c = add(at, n, side * reach)
        s = 5.0
        out.append(Polygon(((c[0], c[1] - s), (c[0] + s, c[1]), (c[0], c[1] + s),
                            (c[0] - s, c[1])), LANDMARK_INK, "#ffffff", 1.0))
        text = landmark_name(lm)
        w = text_width(text, LANDMARK_FONT) + 2
        out_ = reach + 8 + w / 2 * abs(n[0]) + 7 * abs(n[1])
        spots = [add(at, n, sign * (out_ + extra)) for sign in (side, -side)
                 for extra in (0.0, 16.0, 32.0)] + [at]
        labels = [Label(x, y, text, LANDMARK_FONT, LANDMARK_INK, italic=True, halo=True)
                  for x, y in spots]
        label = next((lb for lb in labels if not _hits(label_rect(lb), taken)), labels[-1])
        taken.append(label_rect(label))
        out.append(label)
    return out


def _pairs(m: NavMap, plan: FloorPlan) -> dict[tuple[Point, Point], list[Edge]]:
    """Edges between two different open points, keyed by the pair of points (sorted)."""
    types = {n.id: n.type for n in m.nodes}
    pairs: dict[tuple[Point, Point], list[Edge]] = defaultdict(list)
    for e in m.edges:
        if types[e.source] in OPEN_TYPES and types[e.target] in OPEN_TYPES:
            a, b = plan.points[e.source], plan.points[e.target]
            pairs[(min(a, b), max(a, b))].append(e)
    return pairs


def _corridor_shapes(scene: Scene, m: NavMap, plan: FloorPlan, band: float,
                     taken: list[Rect]) -> None:
    """Bands, joins for turns between separate points, hall marks, and the place names."""
    along = {(min(a, b), max(a, b)) for ps in plan.corridors.values()
             for a, b in zip(ps, ps[1:], strict=False)}
    pairs = _pairs(m, plan)
    for corridor, points in sorted(plan.corridors.items()):
        scene.add("band", *_band(points, band), **{"data-place": plan.place_of[corridor]})
    for (a, b), edges in sorted(pairs.items()):
        hall = all(e.behavior in HALL_BEHAVIORS for e in edges)
        if a != b and (a, b) not in along:
            join = Line((a, b), EDGE_INK, 1.8, dash=(5.0, 3.5)) if hall else None
            scene.add("band join", *([join] if join else _band((a, b), band)))
    halls = sorted({plan.points[e.source] for e in m.edges if e.behavior in HALL_BEHAVIORS})
    if halls:
        scene.add("hall", *[Dot(x, y, band * 0.85, HALL_FILL, HUB_STROKE["hall"], 1.5)
                            for x, y in halls])
    bands = _band_rects(plan, band)
    labels = [_place_label(points, plan.place_of[c], taken, bands)
              for c, points in sorted(plan.corridors.items())
              if not c.startswith(f"{plan.place_of[c]}#") or c.endswith("#0")]
    scene.add("place-labels", *labels)
    for (a, b), edges in sorted(pairs.items()):
        marks = _fold(edges, plan, a) if a != b else [lm for e in edges for lm in e.landmarks]
        if marks:
            q = b if a != b else add(a, (1.0, 0.0), 1.0)
            scene.add("landmarks", *_landmarks(a, q, marks, band / 2 + 1, taken),
                      title="; ".join(f"{e.source} {e.attr_token()} {e.target}" for e in edges))


def _door_shapes(scene: Scene, m: NavMap, plan: FloorPlan, band: float,
                 taken: list[Rect]) -> None:
    """A door line from each room to each door point, and ``oio`` between rooms."""
    by_room: dict[tuple[str, Point], list[Edge]] = defaultdict(list)
    types = {n.id: n.type for n in m.nodes}
    for e in m.edges:
        if e.behavior in DOOR_BEHAVIORS:
            room, node = (e.source, e.target) if types[e.source] not in OPEN_TYPES else \
                (e.target, e.source)
            by_room[(room, plan.points[node])].append(e)
    for (room, spot), edges in sorted(by_room.items()):
        box = plan.rooms[room]
        p = exit_point((box.x, box.y), spot, box, 0.0)
        q = lerp(spot, p, min(1.0, (band / 2) / max(length(spot, p), 1e-9)))
        shapes: list[Shape] = [Line((p, q), DOOR_INK, 2.0)]
        marks = [lm for e in edges for lm in e.landmarks]
        if marks:
            shapes += _landmarks(p, q, marks, 7.0, taken)
        scene.add("edge edge-door", *shapes, title="; ".join(
            f"{e.source} {e.attr_token()} {e.target}" for e in edges),
            **{"data-source": room, "data-target": next(
                e.target if e.source == room else e.source for e in edges)})
    for u, v in sorted({(min(e.source, e.target), max(e.source, e.target))
                        for e in m.edges if e.behavior == "oio"}):
        a, b = plan.rooms[u], plan.rooms[v]
        p = exit_point((a.x, a.y), (b.x, b.y), a, 2.0)
        q = exit_point((b.x, b.y), (a.x, a.y), b, 2.0)
        scene.add("edge edge-oio", Line((p, q), EDGE_INK, 1.2, dash=(2.0, 3.0)),
                  title=f"{u} oio {v}", **{"data-source": u, "data-target": v})


def draw_floor_plan(scene: Scene, m: NavMap, plan: FloorPlan, band: float
                    ) -> tuple[list[Rect], list[Rect]]:
    """The plan under any route; returns the label boxes drawn and, of them, the place
    names' (badges keep off them, off names first)."""
    taken: list[Rect] = list(plan.rooms.values())
    _corridor_shapes(scene, m, plan, band, taken)
    _door_shapes(scene, m, plan, band, taken)
    names = [label_rect(shape) for group in scene.groups if group.cls == "place-labels"
             for shape in group.shapes if isinstance(shape, Label)]
    return taken[len(plan.rooms):], names


def draw_floor_nodes(scene: Scene, m: NavMap, plan: FloorPlan) -> None:
    """Position dots (one per heading) and room boxes, each a ``g.node`` with its id."""
    for node in m.nodes:
        if node.type in OPEN_TYPES:
            x, y = plan.lanes[node.id]
            hit = POSITION_ID.match(node.id)
            where = f"position {hit['pos']}, heading {hit['heading']}" if hit else node.type
            scene.add("node node-position", Dot(x, y, 3.4, HUB_STROKE["corridor"], "#ffffff",
                                                1.0),
                      title=f"{node.place_id} {where} ({node.id})",
                      **{"data-node-id": node.id, "data-node-type": node.type,
                         "data-place": node.place_id})
            continue
        box = plan.rooms[node.id]
        shape = Box(box.left, box.top, box.w, box.h, TYPE_COLORS[node.type], "#ffffff", 1.0, 5.0)
        label = Label(box.x, box.y, node_label(node), LABEL_SIZE, "#ffffff", bold=True)
        title = f"{node_label(node)} ({node.id}, {node.type})" if node.name else \
            f"{node.id} ({node.type})"
        scene.add(f"node node-{node.type}", shape, label, title=title,
                  **{"data-node-id": node.id, "data-node-type": node.type})

