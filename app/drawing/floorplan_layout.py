"""Where a fine-grained map goes on the page: a floor plan in corridor steps.

A fine map's corridors are position nodes such as ``C-2@3:E`` (corridor C-2,
position 3, heading E) with ``"place": "C-2"``, and its ``x``/``y`` are a
layout in corridor steps with each heading as a lane and each room half a step
beside its door. Here the two headings at one position become one point, each
corridor one band through its points, and each room a labelled box just beside
its door, pushed along the corridor where two rooms would overlap. The scale
is chosen so the plan fits a page (``FloorPlanConfig.max_width``) with labels
at their full size.

>>> from app.maps import NavMap
>>> m = NavMap.model_validate({"id": "t", "nodes": [
...     {"id": "C-1@0:E", "type": "corridor", "place": "C-1", "x": 0, "y": -0.1},
...     {"id": "C-1@0:W", "type": "corridor", "place": "C-1", "x": 0, "y": 0.1},
...     {"id": "C-1@1:E", "type": "corridor", "place": "C-1", "x": 1, "y": -0.1},
...     {"id": "C-1@1:W", "type": "corridor", "place": "C-1", "x": 1, "y": 0.1},
...     {"id": "O-1", "type": "office", "x": 1, "y": 0.5}],
...     "edges": [{"source": "C-1@0:E", "behavior": "cf", "target": "C-1@1:E"},
...               {"source": "C-1@1:W", "behavior": "cf", "target": "C-1@0:W"},
...               {"source": "O-1", "behavior": "ool", "target": "C-1@1:E"}]})
>>> is_floor_plan(m)
True
>>> plan = floor_plan(m)
>>> plan.points["C-1@1:E"] == plan.points["C-1@1:W"], len(plan.corridors["C-1"])
(True, 2)
>>> plan.rooms["O-1"].y < plan.points["C-1@1:E"][1]  # north of its door: up the page
True
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from app.drawing.geometry import Point, Rect, text_width
from app.drawing.layout import node_label
from app.drawing.stress import separate
from app.maps.schema import OPEN_TYPES, Landmark, NavMap, Node

__all__ = ["DOOR_BEHAVIORS", "LANDMARK_FONT", "POSITION_ID", "FloorPlan", "FloorPlanConfig",
           "floor_plan", "is_floor_plan", "landmark_name", "position_name"]

POSITION_ID = re.compile(r"^(?P<corridor>.+)@(?P<pos>-?\d+):(?P<heading>[NESW])$")
DOOR_BEHAVIORS = frozenset({"ool", "oor", "iol", "ior"})
LANDMARK_FONT = 10.0  # px; a landmark's name


@dataclass(frozen=True)
class FloorPlanConfig:
    font: float = 11.0  # px; room label size, sets the box widths
    room_height: float = 22.0  # px; height of a room's box
    min_room_width: float = 40.0  # px; narrowest box, so short ids stay clickable
    band: float = 22.0  # px; width of a corridor band (both lanes)
    lane: float = 4.5  # px; a heading's dot sits this far off the band's centre line
    gap: float = 6.0  # px; space kept between a band and a room, and between rooms
    max_step: float = 150.0  # px; one corridor step at most (small maps stay small)
    min_step: float = 40.0  # px; one corridor step at least (large maps grow instead)
    max_width: float = 1300.0  # px; the plan is fitted to this width (the panel is extra)
    max_height: float = 1300.0  # px; and to this height
    margin: float = 30.0  # px; empty border around the drawing


@dataclass(frozen=True)
class FloorPlan:
    points: dict[str, Point]  # every node: its position's point, or its room's box centre
    lanes: dict[str, Point]  # open nodes: the dot for their heading, beside the point
    rooms: dict[str, Rect]  # room-like nodes: their box
    doors: dict[str, tuple[Point, ...]]  # room -> the points of its doors
    corridors: dict[str, tuple[Point, ...]]  # corridor (or group) -> its points in order
    place_of: dict[str, str]  # corridor (or group) -> the place it belongs to
    step: float  # px per corridor step
    width: float
    height: float


def is_floor_plan(m: NavMap) -> bool:
    """A fine-grained map (nodes name their places) with coordinates on every node."""
    return any(n.place is not None and n.place != n.id for n in m.nodes) and \
        all(n.x is not None and n.y is not None for n in m.nodes)


def position_name(node: Node) -> str:
    """How a person reads a position: ``C-2 · 3 E`` for ``C-2@3:E``.

    >>> position_name(Node(id="C-2#1@3:E", type="corridor", place="C-2"))
    'C-2 · 3 E'
    """
    hit = POSITION_ID.match(node.id)
    if node.type not in OPEN_TYPES or hit is None:
        return node_label(node)
    return f"{node.place_id} \u00b7 {hit['pos']} {hit['heading']}"


def _point_key(node: Node) -> tuple[str, int | str]:
    """Nodes with one key share a point: the headings at one position of one corridor."""
    hit = POSITION_ID.match(node.id)
    return (hit["corridor"], int(hit["pos"])) if hit else (node.id, node.id)


def _room_size(node: Node, cfg: FloorPlanConfig) -> tuple[float, float]:
    w = max(cfg.min_room_width, text_width(node_label(node), cfg.font, bold=True) + 12)
    return w, cfg.room_height


def landmark_name(lm: Landmark) -> str:
    """A landmark as a floor plan names it (its side is where it is drawn): ``2×chair``."""
    return f"{lm.count}\u00d7{lm.type}" if lm.count and lm.count > 1 else lm.type


def _step(m: NavMap, raw: dict[str, Point], cfg: FloorPlanConfig, widest: float) -> float:
    """Px per corridor step: room for two room labels side by side and a landmark's name
    between them, within the page."""
    xs, ys = [p[0] for p in raw.values()], [p[1] for p in raw.values()]
    span_x, span_y = max(max(xs) - min(xs), 1.0), max(max(ys) - min(ys), 1.0)
    names = [text_width(landmark_name(lm), LANDMARK_FONT) + 10 for e in m.edges
             for lm in e.landmarks]
    room_room = widest + cfg.gap + max(names, default=14.0)
    fit = min((cfg.max_width - 2 * cfg.margin - widest) / span_x,
              (cfg.max_height - 2 * cfg.margin - 2 * cfg.room_height) / span_y)
    return max(cfg.min_step, min(cfg.max_step, max(room_room, cfg.min_step), fit))


def _centres(m: NavMap, raw: dict[str, Point], step: float, lane: float
             ) -> tuple[dict[str, Point], dict[str, Point]]:
    """The shared point of each open node's position, and the dot of its own heading."""
    groups: dict[tuple[str, int | str], list[str]] = defaultdict(list)
    for n in m.nodes:
        if n.type in OPEN_TYPES:
            groups[_point_key(n)].append(n.id)
    points: dict[str, Point] = {}
    lanes: dict[str, Point] = {}
    for ids in groups.values():
        cx = sum(raw[i][0] for i in ids) / len(ids)
        cy = sum(raw[i][1] for i in ids) / len(ids)
        for i in ids:
            dx, dy = raw[i][0] - cx, raw[i][1] - cy
            d = math.hypot(dx, dy)
            points[i] = (cx * step, cy * step)
            lanes[i] = points[i] if d < 1e-9 else \
                (cx * step + lane * dx / d, cy * step + lane * dy / d)
    return points, lanes


def _corridors(m: NavMap, points: dict[str, Point]) -> tuple[dict[str, tuple[Point, ...]],
                                                              dict[str, str]]:
    by_key: dict[str, dict[int | str, Point]] = defaultdict(dict)
    place_of: dict[str, str] = {}
    for n in m.nodes:
        if n.type not in OPEN_TYPES:
            continue
        corridor, pos = _point_key(n)
        by_key[corridor][pos] = points[n.id]
        place_of[corridor] = n.place_id
    out: dict[str, tuple[Point, ...]] = {}
    for corridor, spots in by_key.items():
        ordered = [spots[k] for k in sorted(spots, key=lambda k: (0, k, "")
                                            if isinstance(k, int) else (1, 0, str(k)))]
        out[corridor] = tuple(p for i, p in enumerate(ordered) if i == 0 or p != ordered[i - 1])
    return out, place_of


def _door_points(m: NavMap, points: dict[str, Point]
                 ) -> tuple[dict[str, tuple[Point, ...]], dict[str, str]]:
    """Each room's door points, and the corridor of its first door."""
    types = {n.id: n.type for n in m.nodes}
    index = m.node_index()
    doors: dict[str, list[Point]] = defaultdict(list)
    corridor_of: dict[str, str] = {}
    for e in sorted(m.edges, key=lambda e: (e.source, e.behavior, e.target)):
        if e.behavior not in DOOR_BEHAVIORS:
            continue
        room, spot = (e.source, e.target) if types[e.source] not in OPEN_TYPES else \
            (e.target, e.source)
        p = points[spot]
        if p not in doors[room]:
            doors[room].append(p)
        corridor_of.setdefault(room, _point_key(index[spot])[0])
    return {room: tuple(sorted(ps)) for room, ps in doors.items()}, corridor_of


def _beside(door: Point, towards: Point, size: tuple[float, float], cfg: FloorPlanConfig
            ) -> Point:
    """The centre of a box just off the band at ``door``, on the side of ``towards``."""
    dx, dy = towards[0] - door[0], towards[1] - door[1]
    if abs(dx) < 1e-9 and abs(dy) < 1e-9:
        dx, dy = 0.0, -1.0
    d = math.hypot(dx, dy)
    ux, uy = dx / d, dy / d
    reach = cfg.band / 2 + cfg.gap + abs(ux) * size[0] / 2 + abs(uy) * size[1] / 2
    return (door[0] + ux * reach, door[1] + uy * reach)


def _band_boxes(corridors: dict[str, tuple[Point, ...]], band: float
                ) -> tuple[np.ndarray, list[str]]:
    """Each band segment's bounding box ``(S, 2, 2)`` (centre, half size), and its corridor."""
    out, owner = [], []
    for corridor, points in sorted(corridors.items()):
        segs = list(zip(points, points[1:], strict=False)) or [(points[0], points[0])]
        for (ax, ay), (bx, by) in segs:
            out.append([[(ax + bx) / 2, (ay + by) / 2],
                        [abs(bx - ax) / 2 + band / 2, abs(by - ay) / 2 + band / 2]])
            owner.append(corridor)
    return np.array(out, dtype=float).reshape(-1, 2, 2), owner


def _off_bands(pos: np.ndarray, half: np.ndarray, bands: np.ndarray, others: np.ndarray,
               slide: tuple[np.ndarray, np.ndarray], gap: float) -> bool:
    """Slide each room that lies on another corridor's band along its own corridor, inwards
    (``slide``: each room's axis and direction); ``others[r]`` masks the bands it may not
    touch. True if any moved."""
    along, inward = slide
    moved = False
    for r in range(len(pos)):
        over = half[r] + bands[:, 1] + gap - np.abs(pos[r] - bands[:, 0])  # (S, 2)
        hit = (over > 1e-6).all(axis=1) & others[r]  # (S,)
        if not hit.any():
            continue
        axis, sign = int(along[r]), float(inward[r])
        need = half[r, axis] + bands[hit, 1, axis] + gap - \
            sign * (pos[r, axis] - bands[hit, 0, axis])  # (H,)
        pos[r, axis] += sign * float(need.max())
        moved = True
    return moved


def _apart(pos: np.ndarray, half: np.ndarray, along: np.ndarray, gap: float) -> bool:
    """Push each overlapping pair of rooms apart along their corridor; True if any moved."""
    moved = False
    for a in range(len(pos)):
        for b in range(a + 1, len(pos)):
            over = half[a] + half[b] + gap - np.abs(pos[b] - pos[a])  # (2,)
            if not (over > 1e-6).all():
                continue
            axis = int(along[a]) if along[a] == along[b] else int(np.argmin(over))
            sign = 1.0 if pos[b, axis] >= pos[a, axis] else -1.0
            # only a room that slides this way moves: none is pushed into its own band
            share = np.array([along[a] == axis, along[b] == axis], dtype=float)
            share = share / share.sum() if share.sum() else np.array([0.5, 0.5])
            pos[a, axis] -= sign * over[axis] * share[0]
            pos[b, axis] += sign * over[axis] * share[1]
            moved = True
    return moved


def _place_rooms(m: NavMap, raw: dict[str, Point], step: float,
                 doors: tuple[dict[str, tuple[Point, ...]], dict[str, str]],
                 corridors: dict[str, tuple[Point, ...]], cfg: FloorPlanConfig
                 ) -> dict[str, Rect]:
    """Each room beside its door, then slid along its corridor off bands and other rooms."""
    sizes = {n.id: _room_size(n, cfg) for n in m.nodes if n.type not in OPEN_TYPES}
    ids = sorted(sizes)
    if not ids:
        return {}
    pos = np.zeros((len(ids), 2))  # (R, 2)
    along = np.zeros(len(ids), dtype=int)  # (R,): 0 slides along x, 1 along y
    inward = np.ones(len(ids))  # (R,): which way along it is into the room's corridor
    for k, room in enumerate(ids):
        given = (raw[room][0] * step, raw[room][1] * step)
        spots = doors[0].get(room, ())
        pos[k] = _beside(spots[0], given, sizes[room], cfg) if len(spots) == 1 else given
        if len(spots) == 1:
            across = (abs(given[0] - spots[0][0]), abs(given[1] - spots[0][1]))
            along[k] = 0 if across[1] >= across[0] else 1
            inward[k] = _inward(spots[0], corridors[doors[1][room]], int(along[k]))
    half = np.array([sizes[i] for i in ids], dtype=float) / 2  # (R, 2)
    bands, owner = _band_boxes(corridors, cfg.band)  # (S, 2, 2)
    own = [doors[1].get(room) for room in ids]
    others = np.array([[o != c for o in owner] for c in own], dtype=bool).reshape(
        len(ids), len(owner))  # (R, S)
    for _ in range(100):
        if not (_off_bands(pos, half, bands, others, (along, inward), cfg.gap - 0.5)
                | _apart(pos, half, along, cfg.gap)):
            break
    pos = separate(pos, half, cfg.gap)  # anything still touching, whichever way is shortest
    return {r: Rect(float(p[0]), float(p[1]), *sizes[r]) for r, p in zip(ids, pos, strict=True)}


def _inward(door: Point, points: tuple[Point, ...], axis: int) -> float:
    """+1 or -1: from ``door`` along ``axis`` towards the rest of its corridor."""
    mean = sum(p[axis] for p in points) / len(points)
    return -1.0 if mean < door[axis] - 1e-6 else 1.0


def floor_plan(m: NavMap, config: FloorPlanConfig | None = None) -> FloorPlan:
    """Points, bands and room boxes in pixels, translated so the plan starts at the margin."""
    cfg = config or FloorPlanConfig()
    raw = {n.id: (float(n.x or 0.0), -float(n.y or 0.0)) for n in m.nodes}  # y down
    widest = max((_room_size(n, cfg)[0] for n in m.nodes if n.type not in OPEN_TYPES),
                 default=cfg.min_room_width)
    step = _step(m, raw, cfg, widest)
    points, lanes = _centres(m, raw, step, cfg.lane)
    doors, door_corridor = _door_points(m, points)
    corridors, place_of = _corridors(m, points)
    rooms = _place_rooms(m, raw, step, (doors, door_corridor), corridors, cfg)
    xs = [p[0] for p in points.values()] + [r.left for r in rooms.values()] + \
        [r.left + r.w for r in rooms.values()]
    ys = [p[1] for p in points.values()] + [r.top for r in rooms.values()] + \
        [r.top + r.h for r in rooms.values()]
    pad = cfg.band / 2
    dx, dy = cfg.margin + pad - min(xs), cfg.margin + pad - min(ys)

    def move(p: Point) -> Point:
        return (p[0] + dx, p[1] + dy)

    boxes = {r: Rect(b.x + dx, b.y + dy, b.w, b.h) for r, b in rooms.items()}
    all_points = {i: move(p) for i, p in points.items()} | {r: (b.x, b.y) for r, b in
                                                             boxes.items()}
    return FloorPlan(
        points=all_points, lanes={i: move(p) for i, p in lanes.items()}, rooms=boxes,
        doors={r: tuple(move(p) for p in ps) for r, ps in doors.items()},
        corridors={c: tuple(move(p) for p in ps) for c, ps in corridors.items()},
        place_of=place_of, step=step, width=max(xs) + dx + pad + cfg.margin,
        height=max(ys) + dy + pad + cfg.margin)
