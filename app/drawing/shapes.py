"""Backend-neutral drawing primitives: a scene is groups of shapes, drawn in order.

The SVG and PNG writers in :mod:`app.drawing.render` both draw the same scene, so
the two pictures agree. Groups carry the CSS class, ``data-*`` attributes and
tooltip that the SVG keeps for web pages.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from app.drawing.geometry import Point

__all__ = ["Dot", "Group", "Label", "Line", "Polygon", "Box", "Scene", "Shape"]


@dataclass(frozen=True)
class Line:
    points: tuple[Point, ...]
    color: str
    width: float
    dash: tuple[float, ...] | None = None
    opacity: float = 1.0


@dataclass(frozen=True)
class Polygon:
    points: tuple[Point, ...]
    fill: str
    stroke: str | None = None
    width: float = 0.0
    opacity: float = 1.0


@dataclass(frozen=True)
class Box:
    """A rounded rectangle given by its top-left corner."""

    x: float
    y: float
    w: float
    h: float
    fill: str
    stroke: str | None = None
    width: float = 0.0
    radius: float = 0.0
    opacity: float = 1.0
    dash: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Dot:
    x: float
    y: float
    r: float
    fill: str
    stroke: str | None = None
    width: float = 0.0


@dataclass(frozen=True)
class Label:
    """Text centred vertically on ``y``; ``anchor`` places it horizontally."""

    x: float
    y: float
    text: str
    size: float
    color: str
    anchor: Literal["start", "middle", "end"] = "middle"
    bold: bool = False
    italic: bool = False
    halo: bool = False  # a white outline that keeps text readable over lines


Shape = Line | Polygon | Box | Dot | Label


@dataclass
class Group:
    cls: str
    shapes: list[Shape] = field(default_factory=list)
    attrs: dict[str, str] = field(default_factory=dict)
    title: str | None = None


@dataclass
class Scene:
    width: float
    height: float
    background: str
    groups: list[Group] = field(default_factory=list)
    attrs: dict[str, str] = field(default_factory=dict)

    def add(self, cls: str, *shapes: Shape, title: str | None = None, **attrs: str) -> Group:
        group = Group(cls, list(shapes), dict(attrs), title)
        self.groups.append(group)
        return group
