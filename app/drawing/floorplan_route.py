"""A route over a floor plan: a polyline through every position it visits, with a
numbered badge for each behavior and the start and goal marked.

The groups are those of :mod:`app.drawing.overlay` (``class="route"`` with a
``data-route`` of ``casing``, ``line``, ``steps``, ``start`` or ``goal``), so a
page styles both kinds of map alike.
"""

from __future__ import annotations

from app.drawing.floorplan_layout import FloorPlan
from app.drawing.geometry import Point, Rect, arrowhead, exit_point, length, lerp, normal
from app.drawing.overlay import GOAL_INK, ROUTE_INK, START_INK, Badges, Route, tag_shapes
from app.drawing.shapes import Box, Line, Polygon, Scene, Shape

__all__ = ["draw_floor_route_line", "draw_floor_route_marks", "route_points"]

MARK = 14.0  # px; the box ringed round a position at the start or the goal


def _ends(plan: FloorPlan, a: str, b: str) -> tuple[Point, Point]:
    """Where step ``a → b`` is drawn: between the points, off any room's box."""
    p, q = plan.points[a], plan.points[b]
    if a in plan.rooms and p != q:
        p = exit_point(p, q, plan.rooms[a], 1.0)
    if b in plan.rooms and p != q:
        q = exit_point(q, p, plan.rooms[b], 1.0)
    return p, q


def route_points(plan: FloorPlan, route: Route) -> tuple[Point, ...]:
    """The polyline: the start, then each point the route reaches (repeats dropped)."""
    pts: list[Point] = [plan.points[route.start]] if len(route.path) == 1 else []
    for a, b in zip(route.path, route.path[1:], strict=False):
        for p in _ends(plan, a, b):
            if not pts or pts[-1] != p:
                pts.append(p)
    return tuple(pts)


def draw_floor_route_line(scene: Scene, plan: FloorPlan, route: Route) -> None:
    """The route as one thick line under the nodes."""
    pts = route_points(plan, route)
    if len(pts) < 2:
        return
    scene.add("route", Line(pts, "#ffffff", 9.0), **{"data-route": "casing"})
    scene.add("route", Line(pts, ROUTE_INK, 4.5, opacity=0.9), **{"data-route": "line"})


def _mark_box(plan: FloorPlan, node: str) -> Rect:
    if node in plan.rooms:
        return plan.rooms[node]
    x, y = plan.points[node]
    return Rect(x, y, MARK, MARK)


def draw_floor_route_marks(scene: Scene, plan: FloorPlan, route: Route, labels: list[Rect],
                           names: list[Rect] | None = None) -> None:
    """Arrowheads and a badge per behavior (``3 cf``), then the start and goal tags."""
    pts = route_points(plan, route)
    start, goal = _mark_box(plan, route.start), _mark_box(plan, route.path[-1])
    same = route.start == route.path[-1] and bool(route.behaviors)
    leave = pts[1] if len(pts) > 1 else (start.x, start.y + 1.0)
    arrive = pts[-2] if len(pts) > 1 else (goal.x, goal.y - 1.0)
    start_tag = tag_shapes(start, "START", START_INK, leave, -30.0 if same else 0.0)
    goal_tag = tag_shapes(goal, "GOAL", GOAL_INK, arrive, 30.0 if same else 0.0)
    tags = [Rect(b.x + b.w / 2, b.y + b.h / 2, b.w, b.h) for b in (start_tag[1], goal_tag[1])
            if isinstance(b, Box)]
    shapes: list[Shape] = []
    badges = Badges([*plan.rooms.values(), *tags], labels, names, (plan.width, plan.height))
    for i, (a, b) in enumerate(zip(route.path, route.path[1:], strict=False)):
        p, q = _ends(plan, a, b)
        if length(p, q) > 24.0:
            tip = lerp(p, q, 1.0 - 7.0 / length(p, q))
            shapes.append(Polygon(arrowhead(tip, p, 10.0), ROUTE_INK, "#ffffff", 1.0))
        badges.add(lerp(p, q, 0.5), str(i + 1), route.behaviors[i], normal(p, q))
    if route.behaviors:
        scene.add("route", *shapes, *badges.shapes, **{"data-route": "steps"})
    scene.add("route", *start_tag, **{"data-route": "start", "data-node-id": route.start})
    if route.behaviors:
        scene.add("route", *goal_tag, **{"data-route": "goal", "data-node-id": route.path[-1]})
