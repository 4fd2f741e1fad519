"""Plane geometry for drawing maps: points, segments, boxes and arrowheads.

Screen coordinates: x to the right, y down, in pixels.

>>> closest_on_segment((5.0, 3.0), ((0.0, 0.0), (10.0, 0.0)))
(5.0, 0.0)
>>> exit_point((0.0, 0.0), (100.0, 0.0), Rect(0.0, 0.0, 40.0, 20.0))
(20.0, 0.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "Point",
    "Rect",
    "Segment",
    "add",
    "arrowhead",
    "closest_between",
    "closest_on_segment",
    "exit_point",
    "length",
    "lerp",
    "normal",
    "text_width",
]

Point = tuple[float, float]
Segment = tuple[Point, Point]

CHAR_WIDTH = 0.6  # average advance of a DejaVu Sans character, in font sizes


@dataclass(frozen=True)
class Rect:
    """An axis-aligned box given by its centre and full width/height."""

    x: float
    y: float
    w: float
    h: float

    @property
    def left(self) -> float:
        return self.x - self.w / 2

    @property
    def top(self) -> float:
        return self.y - self.h / 2

    def contains(self, p: Point, margin: float = 0.0) -> bool:
        return (abs(p[0] - self.x) <= self.w / 2 + margin
                and abs(p[1] - self.y) <= self.h / 2 + margin)


def text_width(text: str, size: float, *, bold: bool = False) -> float:
    """Estimated rendered width of ``text`` at font ``size`` px."""
    return len(text) * size * (CHAR_WIDTH + (0.05 if bold else 0.0))


def add(p: Point, q: Point, k: float = 1.0) -> Point:
    return (p[0] + k * q[0], p[1] + k * q[1])


def lerp(p: Point, q: Point, t: float) -> Point:
    return (p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t)


def length(p: Point, q: Point) -> float:
    return math.hypot(q[0] - p[0], q[1] - p[1])


def normal(p: Point, q: Point) -> Point:
    """Unit vector pointing to the right of travel from ``p`` to ``q`` on screen."""
    d = length(p, q)
    if d == 0:
        return (0.0, -1.0)
    return (-(q[1] - p[1]) / d, (q[0] - p[0]) / d)


def closest_on_segment(p: Point, seg: Segment) -> Point:
    (ax, ay), (bx, by) = seg
    dx, dy = bx - ax, by - ay
    d2 = dx * dx + dy * dy
    if d2 == 0:
        return (ax, ay)
    t = max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / d2))
    return (ax + t * dx, ay + t * dy)


def closest_between(s: Segment, t: Segment) -> tuple[Point, Point]:
    """The closest pair of points, the first on ``s`` and the second on ``t``.

    >>> closest_between(((0.0, 0.0), (10.0, 0.0)), ((4.0, 5.0), (4.0, 2.0)))
    ((4.0, 0.0), (4.0, 2.0))
    """
    candidates = []
    for p in s:
        q = closest_on_segment(p, t)
        candidates.append((length(p, q), p, q))
    for q in t:
        p = closest_on_segment(q, s)
        candidates.append((length(p, q), p, q))
    hit = _intersection(s, t)
    if hit is not None:
        candidates.append((0.0, hit, hit))
    _, p, q = min(candidates, key=lambda c: c[0])
    return p, q


def _intersection(s: Segment, t: Segment) -> Point | None:
    (x1, y1), (x2, y2) = s
    (x3, y3), (x4, y4) = t
    den = (x1 - x2) * (y3 - y4) - (y1 - y2) * (x3 - x4)
    if abs(den) < 1e-9:
        return None
    u = ((x1 - x3) * (y3 - y4) - (y1 - y3) * (x3 - x4)) / den
    v = ((x1 - x3) * (y1 - y2) - (y1 - y3) * (x1 - x2)) / den
    if 0 <= u <= 1 and 0 <= v <= 1:
        return (x1 + u * (x2 - x1), y1 + u * (y2 - y1))
    return None


def exit_point(inside: Point, outside: Point, box: Rect, margin: float = 0.0) -> Point:
    """Where the segment from ``inside`` towards ``outside`` leaves ``box`` (+ margin)."""
    dx, dy = outside[0] - inside[0], outside[1] - inside[1]
    hw, hh = box.w / 2 + margin, box.h / 2 + margin
    ts = []
    for d, lo, hi, o in ((dx, box.x - hw, box.x + hw, inside[0]),
                         (dy, box.y - hh, box.y + hh, inside[1])):
        if d > 0:
            ts.append((hi - o) / d)
        elif d < 0:
            ts.append((lo - o) / d)
    t = min([1.0, *(x for x in ts if x >= 0)])
    return (inside[0] + t * dx, inside[1] + t * dy)


def arrowhead(tip: Point, tail: Point, size: float) -> tuple[Point, Point, Point]:
    """A triangle with its point at ``tip``, pointing away from ``tail``."""
    d = length(tail, tip) or 1.0
    ux, uy = (tip[0] - tail[0]) / d, (tip[1] - tail[1]) / d
    base = (tip[0] - ux * size, tip[1] - uy * size)
    half = size * 0.55
    return (tip, (base[0] - uy * half, base[1] + ux * half),
            (base[0] + uy * half, base[1] - ux * half))
