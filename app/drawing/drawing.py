"""The map itself as a scene: corridor bands, edges with their landmarks, and nodes.

Edges between two open places (turns, ``sp``, hall crossings) are drawn as
arrows labelled with their behaviors, dashed across a hall. Edges between a
room and a corridor are drawn once per pair as a door line. Self-loops such as
``C-2 cf C-2`` are a small loop on the corridor, or the corridor's band when
the map places its rooms along a line.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Literal

from app.drawing.geometry import (
    Point,
    Rect,
    add,
    arrowhead,
    closest_between,
    closest_on_segment,
    exit_point,
    length,
    lerp,
    normal,
)
from app.drawing.layout import Layout, node_label
from app.drawing.shapes import Box, Dot, Label, Line, Polygon, Scene, Shape
from app.maps.schema import OPEN_TYPES, Edge, Landmark, NavMap

__all__ = ["TYPE_COLORS", "anchor", "clip_between", "draw_edges", "draw_nodes", "loop_shapes"]

TYPE_COLORS = {
    "office": "#3b6fb6", "room": "#3f9b5a", "lab": "#8e5ea2", "kitchen": "#df7a22",
    "bathroom": "#2a9d9d", "corridor": "#eef1f5", "hall": "#f1e7d0",
}
HUB_STROKE = {"corridor": "#8a96a8", "hall": "#b59f70"}
INK = "#2f3b4c"
EDGE_INK = "#5f6b7a"
DOOR_INK = "#b9c1cc"
BAND_FILL = "#e4e8ee"
LANDMARK_INK = "#9a5b2e"
HALL_BEHAVIORS = frozenset({"chl", "chr", "chs"})


def anchor(layout: Layout, node: str, other: str) -> Point:
    """The point of ``node`` (its centre, or a point on its band) nearest to ``other``."""
    return closest_between(layout.segment(node), layout.segment(other))[0]


def clip_between(layout: Layout, a: str, b: str, p: Point, q: Point) -> tuple[Point, Point]:
    """Shorten segment ``p → q`` so it starts outside ``a``'s box and ends outside ``b``'s."""
    box_a, box_b = layout.boxes[a], layout.boxes[b]
    if box_a.contains(p) and not box_a.contains(q):
        p = exit_point(p, q, box_a, 2.0)
    if box_b.contains(q) and not box_b.contains(p):
        q = exit_point(q, p, box_b, 2.0)
    return p, q


def landmark_text(lm: Landmark) -> str:
    count = f"{lm.count}\u00d7" if lm.count and lm.count > 1 else ""
    return f"{count}{lm.type}\u00b7{lm.side[0].upper()}"


def _landmark_marks(p: Point, q: Point, marks: list[Landmark], base: float,
                    fraction: float | None = None) -> list[Shape]:
    """Diamonds with names along ``p → q``, left or right of travel, ``base`` px out."""
    out: list[Shape] = []
    n = normal(p, q)
    for k, lm in enumerate(marks):
        at = lerp(p, q, fraction if fraction is not None else (k + 1) / (len(marks) + 1))
        side = 1.0 if lm.side == "right" else -1.0
        c = add(at, n, side * base)
        s = 4.5
        out.append(Polygon(((c[0], c[1] - s), (c[0] + s, c[1]), (c[0], c[1] + s),
                            (c[0] - s, c[1])), LANDMARK_INK, "#ffffff", 1.0))
        across = side * n[0]  # beside a vertical line the name starts clear of the diamond
        anchor: Literal["start", "middle", "end"] = "middle" if abs(n[0]) < abs(n[1]) \
            else ("start" if across > 0 else "end")
        t = add(at, n, side * (base + (12 if anchor == "middle" else 8)))
        out.append(Label(t[0], t[1], landmark_text(lm), 9.0, LANDMARK_INK, italic=True,
                         halo=True, anchor=anchor))
    return out


def _pair_marks(edges: list[Edge], u: str) -> list[Landmark]:
    """A pair's landmarks as met travelling away from ``u``, each once.

    The way back passes the same things in reverse order on the other side, so
    they are folded onto the first direction instead of being drawn twice.
    """
    out: list[Landmark] = []
    for e in sorted(edges, key=lambda e: e.source != u):
        marks = list(e.landmarks)
        if e.source != u:
            marks = [lm.model_copy(update={"side": "left" if lm.side == "right" else "right"})
                     for lm in reversed(marks)]
        out += [lm for lm in marks if lm not in out]
    return out


def loop_shapes(box: Rect, color: str, width: float) -> tuple[list[Shape], Point]:
    """A small loop on top of a pill, with its arrowhead; returns the shapes and its top."""
    cx, cy, r = box.x, box.top - 8.0, 9.0
    pts = tuple((cx + r * math.cos(math.radians(a)), cy + r * math.sin(math.radians(a)))
                for a in range(120, 420, 15))
    head = arrowhead(pts[-1], pts[-3], 7.0)
    return [Line(pts, color, width), Polygon(head, color)], (cx, cy - r)


def draw_edges(scene: Scene, m: NavMap, layout: Layout) -> None:
    """Bands first, then door lines, connectors and self-loops, each with a tooltip."""
    types = {n.id: n.type for n in m.nodes}
    for hub, (a, b) in sorted(layout.bands.items()):
        scene.add("band", Line((a, b), BAND_FILL, 22.0), Line((a, b), "#ffffff", 1.5,
                                                               dash=(6.0, 6.0)),
                  **{"data-node-id": hub})
    pairs: dict[tuple[str, str], list[Edge]] = defaultdict(list)
    loops: dict[str, list[Edge]] = defaultdict(list)
    for e in m.edges:
        if e.source == e.target:
            loops[e.source].append(e)
        else:
            u, v = sorted((e.source, e.target))
            pairs[(u, v)].append(e)
    for (u, v), edges in sorted(pairs.items()):
        title = "; ".join(f"{e.source} {e.attr_token()} {e.target}" for e in edges)
        attrs = {"data-source": u, "data-target": v}
        if types[u] in OPEN_TYPES and types[v] in OPEN_TYPES:
            scene.add("edge edge-connector", *_connector(layout, edges), title=title, **attrs)
        else:
            scene.add("edge edge-door", *_door(layout, u, v, edges), title=title, **attrs)
    for node, edges in sorted(loops.items()):
        title = "; ".join(f"{e.source} {e.attr_token()} {e.target}" for e in edges)
        scene.add("edge edge-loop", *_loop(layout, node, edges), title=title,
                  **{"data-source": node, "data-target": node})


def _door(layout: Layout, u: str, v: str, edges: list[Edge]) -> list[Shape]:
    p, q = clip_between(layout, u, v, anchor(layout, u, v), anchor(layout, v, u))
    shapes: list[Shape] = [Line((p, q), DOOR_INK, 1.6)]
    straight = sorted({e.behavior for e in edges if e.behavior == "oio"})
    if straight:
        mid = add(lerp(p, q, 0.5), normal(p, q), 9.0)
        shapes.append(Label(mid[0], mid[1], "oio", 9.0, EDGE_INK, halo=True))
    marks = _pair_marks(edges, u)
    if marks:
        shapes += _landmark_marks(p, q, marks, 8.0)
    return shapes


def _connector(layout: Layout, edges: list[Edge]) -> list[Shape]:
    by_dir: dict[tuple[str, str], list[Edge]] = defaultdict(list)
    for e in edges:
        by_dir[(e.source, e.target)].append(e)
    shapes: list[Shape] = []
    for (s, t), group in sorted(by_dir.items()):
        p, q = clip_between(layout, s, t, anchor(layout, s, t), anchor(layout, t, s))
        n = normal(p, q)
        off = 3.5 if (t, s) in by_dir else 0.0
        p, q = add(p, n, off), add(q, n, off)
        names = "/".join(sorted({e.behavior for e in group}))
        hall = all(e.behavior in HALL_BEHAVIORS for e in group)
        if length(p, q) < 6.0:
            shapes.append(Dot(q[0], q[1], 4.0, EDGE_INK))
            at = add(q, n, 12.0)
        else:
            head = arrowhead(q, p, 8.0)
            shaft_end = lerp(q, p, min(1.0, 6.0 / max(length(p, q), 1e-9)))
            shapes += [Line((p, shaft_end), EDGE_INK, 1.8, dash=(5.0, 3.5) if hall else None),
                       Polygon(head, EDGE_INK)]
            at = add(lerp(p, q, 0.42 if off else 0.5), n, 11.0)
        shapes.append(Label(at[0], at[1], names, 10.0, EDGE_INK, bold=True, halo=True))
    marks = _pair_marks(edges, edges[0].source)
    if marks:
        s, t = edges[0].source, edges[0].target
        p, q = clip_between(layout, s, t, anchor(layout, s, t), anchor(layout, t, s))
        shapes += _landmark_marks(p, q, marks, 12.0)
    return shapes


def _placed_mark(layout: Layout, node: str, lm: Landmark) -> tuple[float, Landmark] | None:
    """Where along ``node``'s band a landmark with x/y stands (0 to 1), and the landmark
    with the side of the band it lies on, travelling from the band's start."""
    point = layout.at(*lm.xy) if lm.xy is not None else None
    if point is None:
        return None
    a, b = layout.bands[node]
    dx, dy = b[0] - a[0], b[1] - a[1]
    span = dx * dx + dy * dy or 1.0
    t = ((point[0] - a[0]) * dx + (point[1] - a[1]) * dy) / span
    cross = dx * (point[1] - a[1]) - dy * (point[0] - a[0])  # y down: > 0 is right
    side = lm.side if not cross else ("right" if cross > 0 else "left")
    return min(max(t, 0.02), 0.98), lm.model_copy(update={"side": side})


def _band_marks(layout: Layout, node: str, marks: list[Landmark]) -> list[Shape]:
    """Landmarks along a corridor band: where their x/y put them, or else each in a gap
    between doors where one is free."""
    a, b = layout.bands[node]
    hits = [(lm, _placed_mark(layout, node, lm)) for lm in marks]
    placed = [hit for _, hit in hits if hit is not None]
    marks = [lm for lm, hit in hits if hit is None]
    span = length(a, b) or 1.0
    doors = sorted(length(a, closest_on_segment((box.x, box.y), (a, b))) / span
                   for n, box in layout.boxes.items() if layout.hub_of.get(n) == node and n != node)
    edges = [0.0, *doors, 1.0]
    gaps = sorted(((lo + hi) / 2 for lo, hi in zip(edges, edges[1:], strict=False)
                   if hi - lo > 0.04), key=lambda t: t)
    ideal = [(k + 1) / (len(marks) + 1) for k in range(len(marks))]
    if len(gaps) >= len(marks):
        chosen: list[float] = []
        for t in ideal:
            free = [g for g in gaps if g not in chosen]
            chosen.append(min(free, key=lambda g: abs(g - t)))
        ideal = sorted(chosen)
    out: list[Shape] = []
    for t, lm in placed + list(zip(ideal, marks, strict=True)):
        out += _landmark_marks(lerp(a, b, t - 0.001), lerp(a, b, t + 0.001), [lm], 16.0,
                               fraction=0.5)
    return out


def _loop(layout: Layout, node: str, edges: list[Edge]) -> list[Shape]:
    names = "/".join(sorted({e.behavior for e in edges}))
    marks = [lm for e in edges for lm in e.landmarks]
    if node in layout.bands:
        a, b = layout.bands[node]
        return _band_marks(layout, node, marks) if marks else []
    box = layout.boxes[node]
    shapes, top = loop_shapes(box, EDGE_INK, 1.5)
    shapes.append(Label(top[0] + 14, top[1] + 3, names, 9.0, EDGE_INK, anchor="start",
                        halo=True))
    if marks:
        text = ", ".join(landmark_text(lm) for lm in marks)
        shapes.append(Label(box.x, box.y + box.h / 2 + 10, text, 9.0, LANDMARK_INK,
                            italic=True, halo=True))
    return shapes


def draw_nodes(scene: Scene, m: NavMap, layout: Layout) -> None:
    """One group per node: ``class="node node-<type>"`` and ``data-node-id``."""
    for node in m.nodes:
        box = layout.boxes[node.id]
        is_hub = node.type in OPEN_TYPES
        fill = TYPE_COLORS[node.type]
        stroke = HUB_STROKE.get(node.type, "#ffffff")
        shape = Box(box.left, box.top, box.w, box.h, fill, stroke, 1.5 if is_hub else 1.0,
                    box.h / 2 if is_hub else 5.0)
        label = Label(box.x, box.y, node_label(node), 11.0, INK if is_hub else "#ffffff",
                      bold=True)
        title = f"{node_label(node)} ({node.id}, {node.type})" if node.name else \
            f"{node.id} ({node.type})"
        scene.add(f"node node-{node.type}", shape, label, title=title,
                  **{"data-node-id": node.id, "data-node-type": node.type})
