"""Where each node of a map goes on the page.

When every node has ``x`` and ``y`` (y up, any unit), those are used, scaled so
that no two labels overlap, and corridors whose rooms line up beside them are
drawn as bands along that line. Otherwise the layout is built from the graph:
open places (corridors, halls) are spread out by stress majorization over
their shortest-path distances, and each room sits on a ring around the
corridor it opens onto, leaving gaps towards the neighbouring corridors.
Both are deterministic.

>>> from app.maps import NavMap
>>> m = NavMap.model_validate({"id": "t", "nodes": [
...     {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"}],
...     "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"}]})
>>> lay = layout_map(m)
>>> lay.hub_of["O-1"], lay.from_coordinates
('C-1', False)
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from app.drawing.geometry import Point, Rect, Segment, text_width
from app.drawing.stress import min_scale, separate, stress_layout
from app.maps.schema import OPEN_TYPES, NavMap, Node

__all__ = ["Layout", "LayoutConfig", "layout_map", "node_label", "natural_key"]

TYPE_ORDER = ("office", "room", "lab", "kitchen", "bathroom", "hall", "corridor")


@dataclass(frozen=True)
class LayoutConfig:
    font: float = 11.0  # px; node label size, sets the box widths
    room_height: float = 24.0  # px; height of a room-like node's box
    hub_height: float = 28.0  # px; height of a corridor or hall pill
    min_width: float = 46.0  # px; narrowest box, so short ids stay clickable
    gap: float = 14.0  # px; space kept between any two boxes
    ring_aspect: float = 1.5  # rings are ellipses, wider than tall, as labels are
    band_margin: float = 26.0  # px; a corridor band runs this far past its last door
    band_elongation: float = 1.5  # rooms "line up" when this many times longer than wide
    margin: float = 30.0  # px; empty border around the drawing
    max_hubs_for_stress: int = 400  # beyond this a grid replaces stress majorization


@dataclass(frozen=True)
class Layout:
    boxes: dict[str, Rect]  # every node's box, in pixels
    bands: dict[str, Segment]  # open nodes drawn as a corridor band
    hub_of: dict[str, str]  # each node's open place (itself for hubs)
    from_coordinates: bool
    width: float
    height: float
    frame: tuple[float, float, float] | None = None  # from coordinates: scale, dx, dy

    def at(self, x: float, y: float) -> Point | None:
        """Where the map's point (x, y) lies on the page, when drawn from coordinates."""
        if self.frame is None:
            return None
        scale, dx, dy = self.frame
        return x * scale + dx, -y * scale + dy

    def segment(self, node: str) -> Segment:
        """The band of ``node``, or its centre as a zero-length segment."""
        if node in self.bands:
            return self.bands[node]
        box = self.boxes[node]
        return ((box.x, box.y), (box.x, box.y))


def node_label(node: Node) -> str:
    return node.name or node.id


def natural_key(text: str) -> tuple[tuple[int, int | str], ...]:
    """Sort ``O-2`` before ``O-10``.

    >>> sorted(["O-10", "O-2", "C-1"], key=natural_key)
    ['C-1', 'O-2', 'O-10']
    """
    return tuple((0, int(p)) if p.isdigit() else (1, p) for p in re.findall(r"\d+|\D+", text))


def _size(node: Node, cfg: LayoutConfig) -> tuple[float, float]:
    is_hub = node.type in OPEN_TYPES
    bold = is_hub
    w = max(cfg.min_width, text_width(node_label(node), cfg.font, bold=bold) + 18)
    return w, cfg.hub_height if is_hub else cfg.room_height


def _from_coordinates(m: NavMap, sizes: dict[str, tuple[float, float]], cfg: LayoutConfig
                      ) -> tuple[dict[str, Point], float]:
    """Each node's centre, and the scale from the map's units to pixels."""
    ids = [n.id for n in m.nodes]
    pos = np.array([[n.x, -(n.y or 0.0)] for n in m.nodes], dtype=float)  # (N, 2), y down
    half = np.array([[sizes[i][0] / 2, sizes[i][1] / 2] for i in ids])  # (N, 2)
    extent = float(max(np.ptp(pos[:, 0]), np.ptp(pos[:, 1]), 1e-9))
    scale = min_scale(pos, half, cfg.gap) if len(ids) <= 1500 else 0.0
    scale = min(max(scale, 300.0 / extent), 6000.0 / extent)
    return {i: (float(p[0] * scale), float(p[1] * scale))
            for i, p in zip(ids, pos, strict=True)}, scale


def _assign_hubs(m: NavMap) -> dict[str, str]:
    """Each room goes with the open place it has most edges to; open places are hubs."""
    types = {n.id: n.type for n in m.nodes}
    links: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for e in m.edges:
        links[e.source][e.target] += 1
        links[e.target][e.source] += 1
    hub_of = {n: n for n, t in types.items() if t in OPEN_TYPES}
    for node in sorted(types, key=natural_key):
        if node in hub_of:
            continue
        opens = {k: v for k, v in links[node].items() if types[k] in OPEN_TYPES}
        if opens:
            hub_of[node] = min(opens, key=lambda k: (-opens[k], natural_key(k)))
    changed = True
    while changed:  # rooms reached only through other rooms join those rooms' hubs
        changed = False
        for node in sorted(types, key=natural_key):
            if node in hub_of:
                continue
            known = sorted((k for k in links[node] if k in hub_of), key=natural_key)
            if known:
                hub_of[node] = hub_of[known[0]]
                changed = True
    for node in types:  # isolated rooms stand alone
        hub_of.setdefault(node, node)
    return hub_of


def _hub_positions(hubs: list[str], m: NavMap, hub_of: dict[str, str], half: np.ndarray,
                   cfg: LayoutConfig) -> np.ndarray:
    """Pixel positions ``(H, 2)`` for hubs whose rings have half sizes ``half`` ``(H, 2)``.

    Neighbouring hubs are asked to sit as far apart as their rings need; stress
    majorization finds positions that keep those graph distances, and a final
    pass pushes apart any rings that still overlap.
    """
    index = {h: i for i, h in enumerate(hubs)}
    reach = half.mean(axis=1)  # (H,)
    g = nx.Graph()
    g.add_nodes_from(hubs)
    for e in m.edges:
        a, b = hub_of[e.source], hub_of[e.target]
        if a != b:
            g.add_edge(a, b, weight=float(reach[index[a]] + reach[index[b]] + 2 * cfg.gap))
    if len(hubs) > cfg.max_hubs_for_stress:
        order = list(nx.bfs_tree(g, hubs[0]))
        order += [h for h in hubs if h not in set(order)]
        side = math.ceil(math.sqrt(len(hubs)))
        step = 2 * float(half.max()) + cfg.gap
        where = {h: (step * (i % side), step * (i // side)) for i, h in enumerate(order)}
        return np.array([where[h] for h in hubs], dtype=float)
    dist = np.full((len(hubs), len(hubs)), -1.0)  # (H, H)
    for src, lengths in nx.all_pairs_dijkstra_path_length(g):
        for dst, d in lengths.items():
            dist[index[src], index[dst]] = d
    step = float(np.mean([d["weight"] for _, _, d in g.edges(data=True)])) if g.edges else \
        2 * float(reach.max()) + 2 * cfg.gap
    # Long chains would run off in a straight line; asking far-apart hubs to sit no
    # further than a few steps folds them into a readable block.
    cap = step * max(5.0, 1.5 * math.sqrt(len(hubs)))
    dist[dist < 0] = cap  # separate components sit a few steps away
    return separate(stress_layout(np.minimum(dist, cap)), half, cfg.gap * 2)


def _ring(count: int, hub: tuple[float, float], sat: tuple[float, float], slots: int,
          cfg: LayoutConfig) -> tuple[float, float]:
    """Radii (rx, ry) of an ellipse whose ``slots`` boxes of size ``sat`` clear each other."""
    if count == 0:
        return 0.0, 0.0
    ry = hub[1] / 2 + sat[1] + 2 * cfg.gap
    angles = [2 * math.pi * j / slots - math.pi / 2 for j in range(slots)]
    while True:
        rx = max(ry * cfg.ring_aspect, hub[0] / 2 + sat[0] / 2 + cfg.gap)
        pts = [(rx * math.cos(a), ry * math.sin(a)) for a in angles]
        clear = all(abs(p[0] - q[0]) >= sat[0] + cfg.gap or abs(p[1] - q[1]) >= sat[1] + 4
                    for i, p in enumerate(pts) for q in pts[i + 1:]) and \
            all(abs(p[0]) >= (hub[0] + sat[0]) / 2 + cfg.gap or
                abs(p[1]) >= (hub[1] + sat[1]) / 2 + cfg.gap for p in pts)
        if clear or ry > 2000:
            return rx, ry
        ry *= 1.08


def _flower(m: NavMap, sizes: dict[str, tuple[float, float]], hub_of: dict[str, str],
            cfg: LayoutConfig) -> dict[str, Point]:
    hubs = sorted({h for h in hub_of.values()}, key=natural_key)
    types = {n.id: n.type for n in m.nodes}
    rank = {t: i for i, t in enumerate(TYPE_ORDER)}
    sats: dict[str, list[str]] = {h: [] for h in hubs}
    for node in sorted(hub_of, key=lambda n: (rank[types[n]], natural_key(n))):
        if hub_of[node] != node:
            sats[hub_of[node]].append(node)
    neighbours: dict[str, set[str]] = {h: set() for h in hubs}
    looped = {e.source for e in m.edges if e.source == e.target}
    for e in m.edges:
        a, b = hub_of[e.source], hub_of[e.target]
        if a != b:
            neighbours[a].add(b)
            neighbours[b].add(a)
    rings: dict[str, tuple[float, float, int]] = {}
    for h in hubs:
        n = len(sats[h])
        slots = max(n + len(neighbours[h]) + (h in looped) + 2, 6) if n else 0
        widest = max((sizes[s][0] for s in sats[h]), default=0.0)
        rx, ry = _ring(n, sizes[h], (widest, cfg.room_height), slots, cfg)
        rings[h] = (rx, ry, slots)
    half = np.array([[rings[h][0] + max((sizes[s][0] for s in sats[h]), default=sizes[h][0])
                      / 2, rings[h][1] + cfg.room_height / 2 + 6] for h in hubs])  # (H, 2)
    where = _hub_positions(hubs, m, hub_of, half, cfg)  # (H, 2)
    centre = {h: (float(p[0]), float(p[1])) for h, p in zip(hubs, where, strict=True)}
    out: dict[str, Point] = dict(centre)
    links = sorted({tuple(sorted((a, b))) for a in hubs for b in neighbours[a]})
    crossing = _Lines(np.array([(centre[a], centre[b]) for a, b in links]).reshape(-1, 2, 2))
    for h in hubs:
        if not sats[h]:
            continue
        towards = [centre[o] for o in neighbours[h]]
        if h in looped:  # keep the top free for the loop drawn there
            towards.append((centre[h][0], centre[h][1] - 1.0))
        widest = max(sizes[s][0] for s in sats[h])
        out.update(_place_ring(sats[h], centre[h], rings[h], towards, crossing,
                               (widest / 2 + cfg.gap, cfg.room_height / 2 + cfg.gap)))
    return out


@dataclass(frozen=True)
class _Lines:
    """The lines between hubs, ``(L, 2, 2)``, with each one's bounding box: made once for
    a map, not once for each ring that checks them."""

    segs: np.ndarray
    lo: np.ndarray = field(init=False)  # (L, 2)
    hi: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "lo", self.segs.min(axis=1) if len(self.segs) else self.segs)
        object.__setattr__(self, "hi", self.segs.max(axis=1) if len(self.segs) else self.segs)


def _place_ring(sats: list[str], centre: Point, ring: tuple[float, float, int],
                towards: list[Point], crossing: _Lines, clear: tuple[float, float]
                ) -> dict[str, Point]:
    """Put rooms on the ring's free slots: away from the lines to neighbouring hubs and
    off other hubs' connecting lines (``crossing``) that pass through the ring."""
    rx, ry, slots = ring
    cx, cy = centre
    angles = np.array([2 * math.pi * j / slots - math.pi / 2 for j in range(slots)])  # (S,)
    spots = np.stack([cx + rx * np.cos(angles), cy + ry * np.sin(angles)], axis=1)  # (S, 2)
    blocked = _blocked(spots, crossing, (rx, ry), centre, clear)  # (S,)
    away = np.array([math.atan2((p[1] - cy) / ry, (p[0] - cx) / rx) for p in towards])
    if len(away):
        diff = np.abs(np.remainder(angles[:, None] - away[None, :] + math.pi, 2 * math.pi)
                      - math.pi)  # (S, T)
        gap = diff.min(axis=1)  # (S,)
    else:
        gap = np.zeros(slots)
    best = sorted(range(slots), key=lambda j: (bool(blocked[j]), -round(float(gap[j]), 9), j))
    chosen = sorted(best[:len(sats)])
    return {node: (float(spots[j, 0]), float(spots[j, 1]))
            for node, j in zip(sats, chosen, strict=True)}


def _blocked(spots: np.ndarray, crossing: _Lines, radii: tuple[float, float],
             centre: Point, clear: tuple[float, float]) -> np.ndarray:
    """Which slots ``(S, 2)`` a box of half size ``clear`` would put on a crossing line."""
    if not len(crossing.segs):
        return np.zeros(len(spots), dtype=bool)
    lo = np.array(centre) - np.array(radii) - np.array(clear)  # ring's bounding box
    hi = np.array(centre) + np.array(radii) + np.array(clear)
    near = (crossing.lo <= hi).all(axis=1) & (crossing.hi >= lo).all(axis=1)
    segs = crossing.segs[near]
    if not len(segs):
        return np.zeros(len(spots), dtype=bool)
    t = np.linspace(0.0, 1.0, 25)[None, :, None]  # (1, 25, 1)
    pts = segs[:, :1, :] + (segs[:, 1:, :] - segs[:, :1, :]) * t  # (L, 25, 2)
    d = np.abs(pts[None, :, :, :] - spots[:, None, None, :])  # (S, L, 25, 2)
    return ((d[..., 0] < clear[0]) & (d[..., 1] < clear[1])).any(axis=(1, 2))


def _axes(pts: np.ndarray) -> list[np.ndarray]:
    """Candidate directions for a band: the two screen axes (preferred), then the principal one."""
    vecs = np.linalg.eigh(np.cov(pts.T))[1]  # (2, 2), columns by ascending variance
    return [np.array([1.0, 0.0]), np.array([0.0, -1.0]), vecs[:, 1]]


def _spread(rel: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Positions along ``axis`` ``(R,)`` and how many times longer than wide they spread."""
    if axis[0] < -1e-9 or (abs(axis[0]) <= 1e-9 and axis[1] > 0):
        axis = -axis  # along +x, or up the screen when vertical
    along = rel @ axis  # (R,)
    across = rel @ np.array([-axis[1], axis[0]])  # (R,)
    return axis, along, float(np.ptp(along)) / max(float(np.ptp(across)), 1.0)


def _loop_marks(m: NavMap, scale: float) -> dict[str, list[Point]]:
    """Each corridor loop's landmarks that give x/y, where they fall among the centres."""
    out: dict[str, list[Point]] = defaultdict(list)
    for e in m.edges:
        if e.source == e.target:
            out[e.source] += [(lm.xy[0] * scale, -lm.xy[1] * scale)
                              for lm in e.landmarks if lm.xy is not None]
    return out


def _bands(m: NavMap, centres: dict[str, Point], hub_of: dict[str, str], cfg: LayoutConfig,
           marks: dict[str, list[Point]]) -> dict[str, Segment]:
    """Corridors whose rooms line up along one axis, as a segment along it, long enough
    for the landmarks ``marks`` places on it."""
    bands: dict[str, Segment] = {}
    types = {n.id: n.type for n in m.nodes}
    for hub in (n for n, t in types.items() if t in OPEN_TYPES):
        rooms = [n for n, h in hub_of.items() if h == hub and n != hub]
        if len(rooms) < 2:
            continue
        pts = np.array([centres[r] for r in rooms] + [centres[hub]])  # (R+1, 2)
        c = np.array(centres[hub])
        fits = [_spread(pts - c, a) for a in _axes(pts)]
        axis, t, ratio = max(fits, key=lambda f: f[2] * (0.8 if f is fits[2] else 1.0))
        if ratio < cfg.band_elongation:
            continue
        t = np.concatenate([t, (np.array(marks.get(hub, []), dtype=float).reshape(-1, 2)
                                - c) @ axis])
        lo, hi = float(t.min()) - cfg.band_margin, float(t.max()) + cfg.band_margin
        a, b = c + lo * axis, c + hi * axis
        bands[hub] = ((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
    return bands


def layout_map(m: NavMap, config: LayoutConfig | None = None) -> Layout:
    """Boxes for every node, translated so the drawing starts at ``config.margin``."""
    cfg = config or LayoutConfig()
    sizes = {n.id: _size(n, cfg) for n in m.nodes}
    hub_of = _assign_hubs(m)
    coords = all(n.x is not None and n.y is not None for n in m.nodes)
    centres, scale = _from_coordinates(m, sizes, cfg) if coords else \
        (_flower(m, sizes, hub_of, cfg), None)
    bands = _bands(m, centres, hub_of, cfg, _loop_marks(m, scale)) \
        if scale is not None else {}
    xs = [centres[i][0] + s * sizes[i][0] / 2 for i in centres for s in (-1, 1)]
    ys = [centres[i][1] + s * sizes[i][1] / 2 for i in centres for s in (-1, 1)]
    for a, b in bands.values():
        xs += [a[0], b[0]]
        ys += [a[1], b[1]]
    dx, dy = cfg.margin - min(xs), cfg.margin - min(ys)
    boxes = {i: Rect(centres[i][0] + dx, centres[i][1] + dy, *sizes[i]) for i in centres}
    moved = {h: ((a[0] + dx, a[1] + dy), (b[0] + dx, b[1] + dy)) for h, (a, b) in bands.items()}
    return Layout(boxes, moved, hub_of, coords, max(xs) + dx + cfg.margin,
                  max(ys) + dy + cfg.margin, None if scale is None else (scale, dx, dy))
