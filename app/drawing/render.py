"""Drawing a map, optionally with a route, as SVG (text) or PNG (bytes).

>>> from app.maps import NavMap
>>> m = NavMap.model_validate({"id": "tiny", "nodes": [
...     {"id": "O-1", "type": "office", "name": "office-1"},
...     {"id": "C-1", "type": "corridor"}, {"id": "R-1", "type": "room"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
...               {"source": "C-1", "behavior": "cf", "target": "C-1"},
...               {"source": "C-1", "behavior": "ior", "target": "R-1"}]})
>>> svg = render_svg(m, start="O-1", behaviors=["oor", "cf", "ior"])
>>> 'data-node-id="R-1"' in svg and '<g class="route" data-route="line">' in svg
True
>>> render_svg(m, start="O-1", behaviors=["oor", "lt"])
Traceback (most recent call last):
...
app.drawing.render.ImpossiblePlan: step 1: 'lt' is not possible at C-1 (valid: cf, ior)
>>> render_png(m)[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
True
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from html import escape as escape_html

from app.drawing.drawing import draw_edges, draw_nodes
from app.drawing.floorplan import draw_floor_nodes, draw_floor_plan
from app.drawing.floorplan_layout import (
    FloorPlanConfig,
    floor_plan,
    is_floor_plan,
    position_name,
)
from app.drawing.floorplan_route import draw_floor_route_line, draw_floor_route_marks
from app.drawing.layout import LayoutConfig, layout_map
from app.drawing.overlay import (
    PANEL_WIDTH,
    Route,
    draw_panel,
    draw_route_lines,
    draw_route_marks,
)
from app.drawing.shapes import Box, Dot, Label, Line, Polygon, Scene
from app.errors import MapError, UnknownStart
from app.graph.behavioral import BehavioralGraph, PlanError
from app.graph.trace import count_paths, trace_behaviors
from app.maps.schema import NavMap

__all__ = ["ImpossiblePlan", "RenderError", "UnknownStart", "build_floor_scene", "build_scene",
           "plan_route",
           "render_png", "render_svg"]

BACKGROUND = "#fbfaf7"
FONT = "DejaVu Sans, Verdana, Arial, sans-serif"


# what XML 1.0 cannot hold: control characters but tab and newlines, surrogates, U+FFFE/F
NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def escape(text: str) -> str:
    """``text`` for an SVG's text or attribute: escaped, with each character that XML
    cannot hold (a map's names may carry any) shown as U+FFFD.

    >>> escape("a<b" + chr(0) + "c") == "a&lt;b" + chr(0xFFFD) + "c"
    True
    """
    return escape_html(NOT_XML.sub("\ufffd", text))


class RenderError(MapError):
    """A drawing was asked for with a start or plan that does not fit the map."""


class ImpossiblePlan(PlanError, RenderError):
    """The behaviors cannot run from the start; ``index`` is the first impossible step, and
    ``location`` the query parameter at fault."""

    def __init__(self, index: int, reason: str, location: str = "query.plan"):
        super().__init__(index, reason)
        self.location = location


def plan_route(navmap: NavMap, start: str | None, behaviors: Sequence[str] | None
               ) -> Route | None:
    """The route to draw: the first node path consistent with the behaviors."""
    if start is None:
        if behaviors:
            raise RenderError("a plan needs a start node")
        return None
    graph = BehavioralGraph(navmap)
    if start not in graph:
        raise UnknownStart(start, navmap.id, location="query.start")
    steps = list(behaviors or [])
    try:
        trace_behaviors(graph, start, steps)
    except PlanError as err:
        raise ImpossiblePlan(err.index, err.reason) from None
    path = graph.paths(start, steps, limit=1)[0]
    return Route(start, tuple(steps), tuple(path), count_paths(graph, start, steps))


FLOOR_LEGEND: tuple[tuple[str, str], ...] = (
    ("band", "corridor, named once"), ("position", "a position: one dot per heading"),
    ("door", "door: exits and entries"), ("oio", "door to door straight across (oio)"),
    ("hall point", "a hall, crossed (chl chr chs)"),
    ("landmark", "landmark, on its side of the corridor"))


def build_floor_scene(navmap: NavMap, route: Route | None = None,
                      config: FloorPlanConfig | None = None) -> Scene:
    """A fine-grained map with coordinates, drawn as a floor plan."""
    cfg = config or FloorPlanConfig()
    plan = floor_plan(navmap, cfg)
    scene = Scene(0.0, 0.0, BACKGROUND, attrs={"data-map-id": navmap.id,
                                                "data-granularity": "fine-grained"})
    labels, names = draw_floor_plan(scene, navmap, plan, cfg.band)
    if route is not None:
        draw_floor_route_line(scene, plan, route)
        scene.attrs.update({"data-start": route.start, "data-goal": route.path[-1]})
    draw_floor_nodes(scene, navmap, plan)
    if route is not None:
        draw_floor_route_marks(scene, plan, route, labels, names)
    panel_height = draw_panel(scene, navmap, plan.width, route, name=position_name,
                              legend=FLOOR_LEGEND)
    scene.width = plan.width + PANEL_WIDTH
    scene.height = max(plan.height, panel_height)
    return scene


def build_scene(navmap: NavMap, route: Route | None = None,
                config: LayoutConfig | None = None) -> Scene:
    """The whole picture; a fine-grained map with coordinates is drawn as a floor plan."""
    if is_floor_plan(navmap):
        return build_floor_scene(navmap, route)
    layout = layout_map(navmap, config)
    scene = Scene(0.0, 0.0, BACKGROUND, attrs={"data-map-id": navmap.id})
    draw_edges(scene, navmap, layout)
    if route is not None:
        draw_route_lines(scene, layout, route)
        scene.attrs.update({"data-start": route.start, "data-goal": route.path[-1]})
    draw_nodes(scene, navmap, layout)
    if route is not None:
        draw_route_marks(scene, navmap, layout, route)
    panel_height = draw_panel(scene, navmap, layout.width, route)
    scene.width = layout.width + PANEL_WIDTH
    scene.height = max(layout.height, panel_height)
    return scene


def render_svg(navmap: NavMap, *, start: str | None = None,
               behaviors: Sequence[str] | None = None) -> str:
    """The map as a standalone SVG document; raises :class:`RenderError` subclasses."""
    return scene_to_svg(build_scene(navmap, plan_route(navmap, start, behaviors)))


def render_png(navmap: NavMap, *, start: str | None = None,
               behaviors: Sequence[str] | None = None, scale: float = 2.0) -> bytes:
    """The same picture as :func:`render_svg`, as PNG bytes (``scale`` pixels per unit)."""
    return scene_to_png(build_scene(navmap, plan_route(navmap, start, behaviors)), scale)


def _num(v: float) -> str:
    return f"{v:.1f}".rstrip("0").rstrip(".")


def _pts(points: Sequence[tuple[float, float]]) -> str:
    return " ".join(f"{_num(x)},{_num(y)}" for x, y in points)


def _svg_shape(s: Box | Line | Polygon | Dot | Label) -> str:
    if isinstance(s, Line):
        dash = f' stroke-dasharray="{" ".join(_num(d) for d in s.dash)}"' if s.dash else ""
        return (f'<polyline points="{_pts(s.points)}" fill="none" stroke="{s.color}" '
                f'stroke-width="{_num(s.width)}" stroke-linecap="round" '
                f'stroke-linejoin="round" opacity="{s.opacity}"{dash}/>')
    if isinstance(s, Polygon):
        stroke = f' stroke="{s.stroke}" stroke-width="{_num(s.width)}"' if s.stroke else ""
        return f'<polygon points="{_pts(s.points)}" fill="{s.fill}"{stroke}/>'
    if isinstance(s, Box):
        stroke = f' stroke="{s.stroke}" stroke-width="{_num(s.width)}"' if s.stroke else ""
        dash = f' stroke-dasharray="{" ".join(_num(d) for d in s.dash)}"' if s.dash else ""
        return (f'<rect x="{_num(s.x)}" y="{_num(s.y)}" width="{_num(s.w)}" '
                f'height="{_num(s.h)}" rx="{_num(s.radius)}" fill="{s.fill}"{stroke}{dash}/>')
    if isinstance(s, Dot):
        stroke = f' stroke="{s.stroke}" stroke-width="{_num(s.width)}"' if s.stroke else ""
        return (f'<circle cx="{_num(s.x)}" cy="{_num(s.y)}" r="{_num(s.r)}" '
                f'fill="{s.fill}"{stroke}/>')
    weight = ' font-weight="bold"' if s.bold else ""
    style = ' font-style="italic"' if s.italic else ""
    halo = (' stroke="#ffffff" stroke-width="3" stroke-linejoin="round" paint-order="stroke"'
            if s.halo else "")
    return (f'<text x="{_num(s.x)}" y="{_num(s.y)}" font-size="{_num(s.size)}" '
            f'fill="{s.color}" text-anchor="{s.anchor}" dominant-baseline="central"'
            f'{weight}{style}{halo}>{escape(s.text)}</text>')


def scene_to_svg(scene: Scene) -> str:
    w, h = _num(scene.width), _num(scene.height)
    attrs = "".join(f' {k}="{escape(v)}"' for k, v in scene.attrs.items())
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" class="navmap" viewBox="0 0 {w} {h}" '
           f'width="{w}" height="{h}" font-family="{FONT}"{attrs}>',
           "<style>.node{cursor:pointer}.node:hover rect{stroke:#212529;stroke-width:2.5}"
           ".node:hover circle{stroke:#212529;stroke-width:2}"
           "</style>",
           f'<rect class="background" width="{w}" height="{h}" fill="{scene.background}"/>']
    for group in scene.groups:
        gattrs = "".join(f' {k}="{escape(v)}"' for k, v in group.attrs.items())
        out.append(f'<g class="{escape(group.cls)}"{gattrs}>')
        if group.title:
            out.append(f"<title>{escape(group.title)}</title>")
        out += [_svg_shape(s) for s in group.shapes]
        out.append("</g>")
    out.append("</svg>")
    return "\n".join(out) + "\n"


def scene_to_png(scene: Scene, scale: float = 2.0) -> bytes:
    """Draw the scene with matplotlib's Agg canvas (no pyplot, no global state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, FancyBboxPatch
    from matplotlib.patches import Polygon as MplPolygon
    from matplotlib.patheffects import withStroke

    pt = 0.72  # points per scene pixel at 100 dpi
    fig = Figure(figsize=(scene.width / 100, scene.height / 100), dpi=100 * scale)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(0, scene.width)
    ax.set_ylim(scene.height, 0)
    ax.set_axis_off()
    fig.patch.set_facecolor(scene.background)
    z = 0
    for group in scene.groups:
        for s in group.shapes:
            z += 1
            if isinstance(s, Line):
                xs, ys = zip(*s.points, strict=True)
                ax.plot(xs, ys, color=s.color, lw=s.width * pt, alpha=s.opacity, zorder=z,
                        solid_capstyle="round", solid_joinstyle="round",
                        dashes=[d / s.width for d in s.dash] if s.dash else (None, None))
            elif isinstance(s, Polygon):
                ax.add_patch(MplPolygon(s.points, closed=True, facecolor=s.fill, zorder=z,
                                        edgecolor=s.stroke or "none", lw=s.width * pt))
            elif isinstance(s, Box):
                ax.add_patch(FancyBboxPatch(
                    (s.x, s.y), s.w, s.h, boxstyle=f"round,pad=0,rounding_size={s.radius}",
                    facecolor=s.fill, edgecolor=s.stroke or "none", lw=s.width * pt,
                    zorder=z, linestyle=(0, [d / max(s.width, 1e-9) for d in s.dash])
                    if s.dash else "solid"))
            elif isinstance(s, Dot):
                ax.add_patch(Circle((s.x, s.y), s.r, facecolor=s.fill, zorder=z,
                                    edgecolor=s.stroke or "none", lw=s.width * pt))
            else:
                ha = {"start": "left", "middle": "center", "end": "right"}[s.anchor]
                ax.text(s.x, s.y, s.text, fontsize=s.size * pt, color=s.color, ha=ha,
                        va="center_baseline", zorder=z, family="DejaVu Sans",
                        fontweight="bold" if s.bold else "normal",
                        fontstyle="italic" if s.italic else "normal",
                        path_effects=[withStroke(linewidth=3 * pt, foreground="#ffffff")]
                        if s.halo else None)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", facecolor=scene.background)
    return buf.getvalue()
