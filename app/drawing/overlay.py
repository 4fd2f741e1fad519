"""A highlighted route over a drawn map, and the side panel with legend and steps.

Every route shape sits in a group with ``class="route"`` and a ``data-route``
of ``casing``, ``line``, ``steps``, ``start`` or ``goal`` (the last two also
carry ``data-node-id``), so a page can style or hide it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from app.drawing.drawing import (
    DOOR_INK,
    EDGE_INK,
    HUB_STROKE,
    INK,
    LANDMARK_INK,
    TYPE_COLORS,
    anchor,
    clip_between,
    loop_shapes,
)
from app.drawing.geometry import Point, Rect, add, arrowhead, length, lerp, normal, text_width
from app.drawing.layout import TYPE_ORDER, Layout, node_label
from app.drawing.shapes import Box, Dot, Label, Line, Polygon, Scene, Shape
from app.maps.schema import OPEN_TYPES, NavMap, Node

__all__ = ["GOAL_INK", "PLACE_LEGEND", "ROUTE_INK", "START_INK", "Badges", "Route", "draw_panel",
           "draw_route_lines", "draw_route_marks", "label_rects", "tag_shapes"]

ROUTE_INK = "#d6336c"
START_INK = "#2b8a3e"
GOAL_INK = "#212529"
PANEL_WIDTH = 270.0


@dataclass(frozen=True)
class Route:
    """The drawn path: ``path[i + 1]`` is where ``behaviors[i]`` leads."""

    start: str
    behaviors: tuple[str, ...]
    path: tuple[str, ...]
    count: int  # node paths consistent with the behaviors; the first is drawn


@dataclass(frozen=True)
class _Run:
    node: str
    steps: tuple[int, ...]  # self-loop steps taken while here
    entry: Point
    exit: Point


def _runs(route: Route, layout: Layout) -> list[_Run]:
    """Consecutive visits to one node, with where the route enters and leaves it."""
    groups: list[tuple[str, list[int]]] = [(route.path[0], [])]
    for i, (a, b) in enumerate(zip(route.path, route.path[1:], strict=False)):
        if a == b:
            groups[-1][1].append(i)
        else:
            groups.append((b, []))
    runs = []
    for k, (node, steps) in enumerate(groups):
        box = layout.boxes[node]
        centre = (box.x, box.y)
        entry = anchor(layout, node, groups[k - 1][0]) if k > 0 else centre
        leave = anchor(layout, node, groups[k + 1][0]) if k + 1 < len(groups) else entry
        if node not in layout.bands:
            entry = leave = centre
        runs.append(_Run(node, tuple(steps), entry, leave))
    return runs


def draw_route_lines(scene: Scene, layout: Layout, route: Route) -> None:
    """The route as one thick line under the nodes (it shows between them)."""
    runs = _runs(route, layout)
    pts: list[Point] = []
    for run in runs:
        pts += [run.entry, run.exit]
    if len(runs) == 1:
        return
    scene.add("route", Line(tuple(pts), "#ffffff", 10.0), **{"data-route": "casing"})
    scene.add("route", Line(tuple(pts), ROUTE_INK, 5.0, opacity=0.9), **{"data-route": "line"})


def label_rects(scene: Scene) -> list[Rect]:
    """Where the labels drawn so far lie (behaviors, landmarks, names), as boxes."""
    rects: list[Rect] = []
    for group in scene.groups:
        for shape in group.shapes:
            if isinstance(shape, Label) and shape.text.strip():
                w = text_width(shape.text, shape.size, bold=shape.bold)
                shift = {"start": w / 2, "end": -w / 2}.get(shape.anchor, 0.0)
                rects.append(Rect(shape.x + shift, shape.y, w + 2, shape.size + 2))
    return rects


def _overlaps(rect: Rect, others: list[Rect]) -> bool:
    return any(abs(r.x - rect.x) < (r.w + rect.w) / 2 and abs(r.y - rect.y) < (r.h + rect.h) / 2
               for r in others)


def _covered(rect: Rect, others: list[Rect]) -> float:
    """How much of ``others`` (in area) ``rect`` covers."""
    return sum(max(0.0, (r.w + rect.w) / 2 - abs(r.x - rect.x)) *
               max(0.0, (r.h + rect.h) / 2 - abs(r.y - rect.y)) for r in others)


class Badges:
    """Step pills such as ``3 lt`` or ``4–6 cf×3``, nudged apart when they would overlap
    (a route that comes back along the same line puts two on one spot), and off the map's
    labels where a nearby spot is free."""

    def __init__(self, obstacles: list[Rect], labels: list[Rect], names: list[Rect] | None = None,
                 size: tuple[float, float] | None = None) -> None:
        self.obstacles = obstacles  # node boxes: a badge on one would hide its label
        self.labels = labels  # behavior and landmark labels: kept clear when there is room
        self.names = names or []  # place names among them: kept clear before any other label
        self.size = size  # the drawing's width and height, where a badge must lie inside
        self.placed: list[Rect] = []
        self.shapes: list[Shape] = []

    def _inside(self, r: Rect) -> bool:
        if self.size is None:
            return True
        return r.w / 2 <= r.x <= self.size[0] - r.w / 2 and r.h / 2 <= r.y <= self.size[1] - r.h / 2

    def add(self, at: Point, number: str, behavior: str, nudge: Point = (0.0, -1.0)) -> None:
        text = f"{number} {behavior}" if behavior else number
        w = max(18.0, text_width(text, 10.0, bold=True) + 10)
        along = (-nudge[1], nudge[0])
        # Whole badge heights first (as before labels counted), then the gaps between them.
        steps = (1.0, 2.0, 3.0, 0.5, 1.5)
        offsets = [(nudge, 0.0)] + [(d, k * sign) for k in steps
                                    for d in (nudge, along) for sign in (21.0, -21.0)]
        spots = [add(at, direction, dist) for direction, dist in offsets]
        rects = [Rect(spot[0], spot[1], w + 4, 22.0) for spot in spots]
        hard = [*self.placed, *self.obstacles]
        free = [i for i, r in enumerate(rects) if not _overlaps(r, hard) and self._inside(r)]
        near = [i for i in free if abs(offsets[i][1]) <= 42.0]  # still plainly its edge's
        # off a place's name, a step further out if need be; then off other labels
        named = [i for i in free if abs(offsets[i][1]) <= 63.0
                 and not _covered(rects[i], self.names)]
        pool = [i for i in near if i in named] or named or near
        pick = min(pool, key=lambda i: (abs(offsets[i][1]) > 42.0,
                                        _covered(rects[i], self.labels))) if pool else \
            free[0] if free else None
        spot, rect = (spots[pick], rects[pick]) if pick is not None else \
            (at, Rect(at[0], at[1], w + 4, 22.0))
        self.placed.append(rect)
        self.shapes += [Box(spot[0] - w / 2, spot[1] - 9, w, 18, ROUTE_INK, "#ffffff", 1.5, 9.0),
                        Label(spot[0], spot[1], text, 10.0, "#ffffff", bold=True)]


def _steps_text(steps: tuple[int, ...]) -> str:
    first, last = steps[0] + 1, steps[-1] + 1
    return str(first) if first == last else f"{first}\u2013{last}"


def draw_route_marks(scene: Scene, m: NavMap, layout: Layout, route: Route) -> None:
    """Arrowheads, numbered step badges with behaviors, and the start and goal markers."""
    runs = _runs(route, layout)
    step_of_move = [i for i, (a, b) in enumerate(zip(route.path, route.path[1:],
                                                       strict=False)) if a != b]
    shapes: list[Shape] = []
    badges = Badges(list(layout.boxes.values()), label_rects(scene))
    for k, (here, there) in enumerate(zip(runs, runs[1:], strict=False)):
        p, q = clip_between(layout, here.node, there.node, here.exit, there.entry)
        if length(p, q) > 1.0:
            shapes.append(Polygon(arrowhead(q, p, 12.0), ROUTE_INK, "#ffffff", 1.0))
        i = step_of_move[k]
        badges.add(lerp(p, q, 0.5), str(i + 1), route.behaviors[i], normal(p, q))
    for run in runs:
        if run.steps:
            shapes += _loop_badges(layout, run, route, badges)
    if route.behaviors:
        scene.add("route", *shapes, *badges.shapes, **{"data-route": "steps"})
    start, goal = layout.boxes[route.start], layout.boxes[route.path[-1]]
    same = route.start == route.path[-1] and bool(route.behaviors)
    leave = runs[1].entry if len(runs) > 1 else (start.x, start.y + 1.0)
    arrive = runs[-2].exit if len(runs) > 1 else (goal.x, goal.y - 1.0)
    scene.add("route", *tag_shapes(start, "START", START_INK, leave, -30.0 if same else 0.0),
              **{"data-route": "start", "data-node-id": route.start})
    if route.behaviors:
        scene.add("route", *tag_shapes(goal, "GOAL", GOAL_INK, arrive, 30.0 if same else 0.0),
                  **{"data-route": "goal", "data-node-id": route.path[-1]})


def _loop_badges(layout: Layout, run: _Run, route: Route, badges: Badges) -> list[Shape]:
    """Badges for the self-loop steps of one visit; returns the loop drawn for them."""
    names = [route.behaviors[i] for i in run.steps]
    span = length(run.entry, run.exit)
    if run.node in layout.bands and span >= 34.0 * (len(run.steps) + 1):
        box = layout.boxes[run.node]
        ux, uy = (run.exit[0] - run.entry[0]) / span, (run.exit[1] - run.entry[1]) / span
        pill = ((box.x - run.entry[0]) * ux + (box.y - run.entry[1]) * uy) / span
        reach = (abs(ux) * box.w / 2 + abs(uy) * box.h / 2 + 16) / span
        for j, i in enumerate(run.steps):
            t = (j + 1) / (len(run.steps) + 1)
            if abs(t - pill) < reach:  # step off the corridor's own label, on the same side
                t = pill + reach if (t >= pill and pill + reach <= 1) or pill - reach < 0 \
                    else pill - reach
            at = lerp(run.entry, run.exit, t)
            badges.add(at, str(i + 1), route.behaviors[i], normal(run.entry, run.exit))
        return []
    same = len(set(names)) == 1
    label = f"{names[0]}\u00d7{len(names)}" if same and len(names) > 1 else " ".join(names)
    box = layout.boxes[run.node]
    out: list[Shape] = []
    if run.node in layout.bands:
        at = lerp(run.entry, run.exit, 0.5)
    else:
        loop, top = loop_shapes(box, ROUTE_INK, 3.0)
        out += loop
        at = (top[0], top[1] - 11.0)
    badges.add(at, _steps_text(run.steps), label)
    return out


def tag_shapes(box: Rect, text: str, color: str, towards: Point, shift: float) -> list[Shape]:
    """A ring round ``box`` and a tag above or below it, on the side away from ``towards``."""
    w = text_width(text, 9.0, bold=True) + 10
    x = box.x + shift - w / 2
    y = box.top + box.h + 6 if towards[1] < box.y else box.top - 22
    return [Box(box.left - 4, box.top - 4, box.w + 8, box.h + 8, "none", color, 3.0, 8.0),
            Box(x, y, w, 16, color, "#ffffff", 1.0, 4.0),
            Label(x + w / 2, y + 8, text, 9.0, "#ffffff", bold=True)]


PLACE_LEGEND: tuple[tuple[str, str], ...] = (
    ("door", "door: exits and entries"), ("turn", "turn or straight (lt rt sp)"),
    ("hall", "across a hall (chl chr chs)"), ("landmark", "landmark (side L/R)"))


def _legend_mark(kind: str, x0: float, y: float) -> list[Shape]:
    if kind == "landmark":
        return [Polygon(((x0 + 11, y - 4.5), (x0 + 15.5, y), (x0 + 11, y + 4.5), (x0 + 6.5, y)),
                        LANDMARK_INK)]
    if kind == "position":
        return [Dot(x0 + 11, y - 3, 3.4, HUB_STROKE["corridor"], "#ffffff", 1.0),
                Dot(x0 + 11, y + 3, 3.4, HUB_STROKE["corridor"], "#ffffff", 1.0)]
    if kind == "hall point":
        return [Dot(x0 + 11, y, 7.0, TYPE_COLORS["hall"], HUB_STROKE["hall"], 1.2)]
    if kind == "band":
        return [Line(((x0, y), (x0 + 22, y)), "#c3ccd8", 14.0),
                Line(((x0, y), (x0 + 22, y)), "#e7ebf0", 12.0)]
    return [Line(((x0, y), (x0 + 22, y)), DOOR_INK if kind == "door" else EDGE_INK,
                 1.6 if kind == "door" else 1.8,
                 dash=(5.0, 3.5) if kind == "hall" else (2.0, 3.0) if kind == "oio" else None)]


def draw_panel(scene: Scene, m: NavMap, left: float, route: Route | None, *,
               name: Callable[[Node], str] = node_label,
               legend: tuple[tuple[str, str], ...] = PLACE_LEGEND) -> float:
    """Legend and step list right of ``left`` (the map's width); returns the panel's height.

    ``name`` says how a step's node is written; ``legend`` lists (kind, words) with kind
    one of ``door``, ``turn``, ``hall``, ``hall point``, ``landmark``, ``oio``,
    ``position`` or ``band``.
    """
    x0, y = left + 10.0, 30.0
    shapes: list[Shape] = []

    def text(s: str, size: float = 11.0, color: str = INK, dx: float = 0.0, bold: bool = False
             ) -> None:
        shapes.append(Label(x0 + dx, y, s, size, color, anchor="start", bold=bold))

    text(m.id, 16.0, bold=True)
    y += 20
    text(f"{len(m.nodes)} nodes \u00b7 {len(m.edges)} edges", 10.0, EDGE_INK)
    y += 26
    counts: Counter[str] = Counter(n.type for n in m.nodes)
    for t in (t for t in TYPE_ORDER if t in counts):
        hub = t in OPEN_TYPES
        shapes.append(Box(x0, y - 7, 22, 14, TYPE_COLORS[t], HUB_STROKE.get(t), 1.0,
                          7.0 if hub else 3.0))
        text(f"{t} ({counts[t]})", 11.0, dx=30)
        y += 19
    y += 4
    for kind, what in legend:
        shapes += _legend_mark(kind, x0, y)
        text(what, 10.0, EDGE_INK, dx=30)
        y += 18
    if route is not None:
        y += 12
        text("Route", 13.0, bold=True)
        y += 20
        start, goal = m.node_index()[route.start], m.node_index()[route.path[-1]]
        text(f"start  {name(start)}", 10.5, START_INK, bold=True)
        y += 16
        text(f"goal   {name(goal)}", 10.5, GOAL_INK, bold=True)
        y += 16
        if route.count > 1:
            text(f"{route.count} paths fit these behaviors;", 10.0, ROUTE_INK)
            y += 14
            text("the first is drawn", 10.0, ROUTE_INK)
            y += 16
        for i, (b, t) in enumerate(zip(route.behaviors, route.path[1:], strict=True)):
            y += 3
            shapes += [Dot(x0 + 9, y, 8.5, ROUTE_INK),
                       Label(x0 + 9, y, str(i + 1), 9.0, "#ffffff", bold=True)]
            text(b, 10.5, ROUTE_INK, dx=24, bold=True)
            text(f"\u2192 {name(m.node_index()[t])}", 10.5, INK, dx=58)
            y += 17
    scene.add("panel", *shapes)
    return y + 20
