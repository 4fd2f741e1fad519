"""Fine-grained maps drawn as floor plans: page size, rooms, positions and the route."""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from collections import deque
from pathlib import Path

import pytest

from app.data.dataset import DEFAULT_DATA_DIR
from app.drawing.floorplan_layout import FloorPlan, floor_plan, is_floor_plan, position_name
from app.drawing.floorplan_route import route_points
from app.drawing.render import build_scene, plan_route, render_png, render_svg
from app.drawing.shapes import Label
from app.maps.schema import OPEN_TYPES, NavMap
from app.maps.validate import load_map

SVG = "{http://www.w3.org/2000/svg}"
FINE_DIR = DEFAULT_DATA_DIR / "maps-fine"
BUNDLED_FINE = sorted((Path(__file__).resolve().parents[1] / "maps").glob("*-fine.json"))
MAX_WIDTH = 1600.0  # px (SVG units; the PNG is this times its scale)
needs_data = pytest.mark.skipif(not FINE_DIR.exists(), reason=f"no fine maps in {FINE_DIR}")


def fine(name: str) -> NavMap:
    return load_map(FINE_DIR / f"{name}.json")


def farthest_route(m: NavMap, start: str) -> list[str]:
    """Behaviors of a shortest walk from ``start`` to the room farthest from it."""
    rooms = {n.id for n in m.nodes if n.type not in OPEN_TYPES}
    came: dict[str, tuple[str, str] | None] = {start: None}
    queue, last = deque([start]), start
    while queue:
        node = queue.popleft()
        for e in sorted(m.edges, key=lambda e: (e.behavior, e.target)):
            if e.source == node and e.target not in came:
                came[e.target] = (node, e.behavior)
                queue.append(e.target)
                last = e.target if e.target in rooms else last
    behaviors = []
    while (step := came[last]) is not None:
        last, behavior = step
        behaviors.append(behavior)
    return behaviors[::-1]


def overlapping(plan: FloorPlan) -> list[tuple[str, str]]:
    boxes = sorted(plan.rooms.items())
    return [(a, b) for i, (a, p) in enumerate(boxes) for b, q in boxes[i + 1:]
            if abs(p.x - q.x) < (p.w + q.w) / 2 and abs(p.y - q.y) < (p.h + q.h) / 2]


def on_other_bands(plan: FloorPlan, m: NavMap) -> list[str]:
    """Rooms whose box covers a band segment of a corridor that none of its doors is on."""
    own = {r: set(ps) for r, ps in plan.doors.items()}
    bad = []
    for room, box in plan.rooms.items():
        for points in plan.corridors.values():
            if own.get(room, set()) & set(points):
                continue
            for a, b in zip(points, points[1:], strict=False):
                if (min(a[0], b[0]) - 11 < box.x + box.w / 2 and box.left < max(a[0], b[0]) + 11
                        and min(a[1], b[1]) - 11 < box.y + box.h / 2
                        and box.top < max(a[1], b[1]) + 11):
                    bad.append(room)
    return sorted(set(bad))


@needs_data
def test_the_largest_dataset_map_fits_a_page_with_full_size_labels() -> None:
    m = fine("map20")
    assert len(m.edges) == 314 and is_floor_plan(m)
    scene = build_scene(m)
    assert scene.width <= MAX_WIDTH and scene.height <= MAX_WIDTH
    rooms = {n.id for n in m.nodes if n.type not in OPEN_TYPES}
    room_labels = [s for g in scene.groups if g.attrs.get("data-node-id") in rooms
                   for s in g.shapes if isinstance(s, Label)]
    assert len(room_labels) == len(rooms) and min(lb.size for lb in room_labels) >= 11.0
    data = render_png(m, scale=1.0)
    width, height = struct.unpack(">II", data[16:24])
    assert width <= MAX_WIDTH and height <= MAX_WIDTH


@needs_data
@pytest.mark.parametrize("name", ["map20", "map1", "map102", "map133"])
def test_no_two_rooms_overlap_and_none_sits_on_another_corridor(name: str) -> None:
    m = fine(name)
    plan = floor_plan(m)
    assert overlapping(plan) == []
    assert on_other_bands(plan, m) == []


@needs_data
def test_both_headings_share_one_point_and_each_is_a_clickable_node() -> None:
    m = fine("map20")
    plan = floor_plan(m)
    assert plan.points["C-0@2:E"] == plan.points["C-0@2:W"]
    assert plan.lanes["C-0@2:E"] != plan.lanes["C-0@2:W"]
    root = ET.fromstring(render_svg(m))
    assert root.get("data-granularity") == "fine-grained"
    groups = [g for g in root.iter(f"{SVG}g") if "node" in g.get("class", "").split()]
    assert {g.get("data-node-id") for g in groups} == {n.id for n in m.nodes}
    positions = [g for g in groups if "node-position" in g.get("class", "")]
    assert positions and all(not list(g.iter(f"{SVG}text")) for g in positions)  # unlabelled
    places = [t.text for g in root.iter(f"{SVG}g") if g.get("class") == "place-labels"
              for t in g.iter(f"{SVG}text")]
    assert sorted(places) == sorted({n.place_id for n in m.nodes if n.type in OPEN_TYPES})


@needs_data
@pytest.mark.parametrize(("name", "start"), [("map20", "O-11"), ("map1", "B-3")])
def test_the_route_runs_through_every_position_it_visits(name: str, start: str) -> None:
    m = fine(name)
    behaviors = farthest_route(m, start)
    route = plan_route(m, start, behaviors)
    assert route is not None and len(behaviors) >= 8
    plan = floor_plan(m)
    root = ET.fromstring(render_svg(m, start=start, behaviors=behaviors))
    line = next(g for g in root.iter(f"{SVG}g") if g.get("data-route") == "line")
    drawn = [tuple(float(v) for v in p.split(",")) for p in
             next(line.iter(f"{SVG}polyline")).get("points", "").split()]
    for node in route.path:
        if node in plan.rooms:
            continue
        x, y = plan.points[node]
        assert any(abs(x - px) <= 0.06 and abs(y - py) <= 0.06 for px, py in drawn), node
    assert len(route_points(plan, route)) == len(drawn)
    steps = next(g for g in root.iter(f"{SVG}g") if g.get("data-route") == "steps")
    badges = [t.text for t in steps.iter(f"{SVG}text")]
    assert badges == [f"{i + 1} {b}" for i, b in enumerate(behaviors)]


@pytest.mark.parametrize("path", BUNDLED_FINE, ids=[p.stem for p in BUNDLED_FINE])
def test_bundled_fine_maps_draw_as_floor_plans_with_their_landmarks(path: Path) -> None:
    m = load_map(path)
    plan = floor_plan(m)
    assert is_floor_plan(m) and overlapping(plan) == [] and on_other_bands(plan, m) == []
    assert set(plan.corridors) == {n.place_id for n in m.nodes if n.type in OPEN_TYPES}
    scene = build_scene(m)
    assert scene.width <= MAX_WIDTH
    diamonds = [s for g in scene.groups if g.cls == "landmarks" for s in g.shapes
                if not isinstance(s, Label)]
    assert len(diamonds) >= 5


def test_a_position_reads_as_its_place_in_the_panel() -> None:
    m = load_map(BUNDLED_FINE[0])
    start = next(n.id for n in m.nodes if n.type not in OPEN_TYPES)
    behaviors = farthest_route(m, start)
    root = ET.fromstring(render_svg(m, start=start, behaviors=behaviors))
    panel = [t.text or "" for g in root.iter(f"{SVG}g") if g.get("class") == "panel"
             for t in g.iter(f"{SVG}text")]
    route = plan_route(m, start, behaviors)
    assert route is not None
    second = m.node_index()[route.path[1]]
    assert f"\u2192 {position_name(second)}" in panel and "@" not in "".join(panel)
