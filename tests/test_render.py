"""Drawing maps: SVG structure for web pages, PNG output, layouts and route errors."""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from map_factory import fine_grained_doc, navmap, place_level_doc

from app.data.dataset import DEFAULT_DATA_DIR
from app.drawing.layout import Layout, layout_map
from app.drawing.render import (
    ImpossiblePlan,
    RenderError,
    UnknownStart,
    plan_route,
    render_png,
    render_svg,
)
from app.maps.schema import NavMap
from app.maps.validate import load_map

SVG = "{http://www.w3.org/2000/svg}"
BUNDLED = sorted((Path(__file__).resolve().parents[1] / "maps").glob("*.json"))
PLACE_BUNDLED = [p for p in BUNDLED if not p.stem.endswith("-fine")]
DATA_MAPS = sorted((DEFAULT_DATA_DIR / "maps").glob("*.json"))


def classes(el: ET.Element) -> list[str]:
    return el.get("class", "").split()


def parse(svg: str) -> ET.Element:
    return ET.fromstring(svg)


def texts(el: ET.Element) -> list[str]:
    return [t.text or "" for t in el.iter(f"{SVG}text")]


def test_svg_parses_and_every_node_is_a_clickable_group() -> None:
    m = navmap(place_level_doc())
    root = parse(render_svg(m))
    assert root.tag == f"{SVG}svg" and root.get("data-map-id") == "two-halls"
    groups = [g for g in root.iter(f"{SVG}g") if "node" in classes(g)]
    assert {g.get("data-node-id") for g in groups} == {n.id for n in m.nodes}
    for g in groups:
        node = m.node_index()[g.get("data-node-id", "")]
        assert classes(g) == ["node", f"node-{node.type}"]
        assert texts(g) == [node.name or node.id]  # name, else id
    assert not [g for g in root.iter(f"{SVG}g") if "route" in classes(g)]


def test_route_elements_mark_path_start_and_goal() -> None:
    m = navmap(place_level_doc())
    root = parse(render_svg(m, start="O-1", behaviors=["oor", "cf", "lt", "ior"]))
    route = {g.get("data-route"): g for g in root.iter(f"{SVG}g") if classes(g) == ["route"]}
    assert set(route) == {"casing", "line", "steps", "start", "goal"}
    assert root.get("data-start") == "O-1" and root.get("data-goal") == "R-1"
    assert route["start"].get("data-node-id") == "O-1"
    assert route["goal"].get("data-node-id") == "R-1"
    line = next(route["line"].iter(f"{SVG}polyline"))
    assert len(line.get("points", "").split()) >= 4  # it runs from node to node
    steps = route["steps"]
    assert {"1 oor", "2 cf", "3 lt", "4 ior"} <= set(texts(steps))


def test_several_consistent_paths_are_counted_and_the_first_drawn() -> None:
    m = navmap(place_level_doc())
    route = plan_route(m, "O-1", ["oor", "iol"])
    assert route is not None and route.count == 2 and route.path == ("O-1", "C-1", "O-2")
    root = parse(render_svg(m, start="O-1", behaviors=["oor", "iol"]))
    assert root.get("data-goal") == "O-2"
    assert "2 paths fit these behaviors;" in texts(root)


def test_consecutive_self_loops_share_one_badge_on_a_point_corridor() -> None:
    m = navmap(place_level_doc())
    root = parse(render_svg(m, start="O-1", behaviors=["oor", "cf", "cf", "cf", "lt"]))
    steps = next(g for g in root.iter(f"{SVG}g") if g.get("data-route") == "steps")
    assert "2\u20134 cf\u00d73" in texts(steps) and "5 lt" in texts(steps)


def test_self_loops_and_landmarks_are_drawn() -> None:
    m = navmap(place_level_doc())
    root = parse(render_svg(m))
    loops = [g for g in root.iter(f"{SVG}g") if "edge-loop" in classes(g)]
    assert {g.get("data-node-id") or g.get("data-source") for g in loops} == {"C-1", "C-2"}
    everything = texts(root)
    assert "vase\u00b7L" in everything and "lamp\u00b7R" in everything
    titles = [t.text for t in root.iter(f"{SVG}title")]
    assert "C-1 cf[vase-l] C-1" in titles


def test_start_without_plan_marks_only_the_start() -> None:
    root = parse(render_svg(navmap(place_level_doc()), start="K-1"))
    kinds = {g.get("data-route") for g in root.iter(f"{SVG}g") if classes(g) == ["route"]}
    assert kinds == {"start"}


def test_unknown_start_and_impossible_plans_raise_typed_errors() -> None:
    m = navmap(place_level_doc())
    with pytest.raises(UnknownStart, match="start node 'Q-7' is not in map 'two-halls'"):
        render_svg(m, start="Q-7")
    with pytest.raises(ImpossiblePlan) as err:
        render_png(m, start="O-1", behaviors=["oor", "cf", "sp"])
    assert err.value.index == 2 and "'sp' is not possible at C-1" in str(err.value)
    assert isinstance(err.value, RenderError)
    with pytest.raises(ImpossiblePlan, match="unknown behavior 'hop'"):
        render_svg(m, start="O-1", behaviors=["hop"])
    with pytest.raises(RenderError, match="needs a start"):
        render_svg(m, behaviors=["oor"])


def test_png_has_the_signature_and_a_sensible_size() -> None:
    data = render_png(navmap(place_level_doc()), start="O-1", behaviors=["oor", "iol"])
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert 400 < width < 6000 and 200 < height < 6000


def test_labels_are_escaped() -> None:
    doc = place_level_doc()
    doc["nodes"][0]["name"] = "R&D <lab> \"1\""
    root = parse(render_svg(navmap(doc)))
    assert "R&D <lab> \"1\"" in texts(root)


@pytest.mark.parametrize("odd", ["\x00", "\x01", "\x1b", "\ufffe"])
def test_a_name_with_a_character_xml_cannot_hold_still_renders_well_formed(odd: str) -> None:
    doc = place_level_doc()
    doc["nodes"][0]["name"] = f"lab{odd}one"
    svg = render_svg(navmap(doc))
    assert "lab\ufffdone" in texts(parse(svg))  # shown as the replacement character


def overlaps(layout: Layout) -> list[tuple[str, str]]:
    boxes = sorted(layout.boxes.items())
    return [(a, b) for i, (a, p) in enumerate(boxes) for b, q in boxes[i + 1:]
            if abs(p.x - q.x) < (p.w + q.w) / 2 and abs(p.y - q.y) < (p.h + q.h) / 2]


def test_coordinates_are_used_when_every_node_has_them() -> None:
    doc = place_level_doc()
    for i, node in enumerate(doc["nodes"]):
        node["x"], node["y"] = float(i % 3) * 5, float(i // 3) * 4
    lay = layout_map(navmap(doc))
    assert lay.from_coordinates and not overlaps(lay)
    b = lay.boxes
    assert b["O-1"].x < b["O-2"].x < b["O-3"].x  # x grows to the right
    assert b["O-1"].y > b["R-1"].y  # y grows upwards, the screen's grows down
    doc["nodes"][0].pop("x")
    assert not layout_map(navmap(doc)).from_coordinates


def test_layout_is_deterministic() -> None:
    m = navmap(place_level_doc())
    assert layout_map(m) == layout_map(m)
    assert render_svg(m, start="O-1", behaviors=["oor"]) == \
        render_svg(m, start="O-1", behaviors=["oor"])


def test_fine_grained_and_corridorless_maps_render() -> None:
    fg = navmap(fine_grained_doc())
    root = parse(render_svg(fg, start="O-1", behaviors=["oor", "cf", "cf", "iol"]))
    assert root.get("data-goal") == "R-1" and not overlaps(layout_map(fg))
    rooms = NavMap.model_validate({"id": "rooms", "nodes": [
        {"id": "O-1", "type": "office"}, {"id": "O-2", "type": "office"},
        {"id": "R-9", "type": "room"}],
        "edges": [{"source": "O-1", "behavior": "oio", "target": "O-2"}]})
    assert "oio" in texts(parse(render_svg(rooms, start="O-1", behaviors=["oio"])))


def test_a_large_map_renders() -> None:
    nodes = [{"id": f"C-{i}", "type": "corridor"} for i in range(60)]
    nodes += [{"id": f"O-{i}", "type": "office"} for i in range(240)]
    edges = [{"source": f"C-{i}", "behavior": "lt", "target": f"C-{i + 1}"} for i in range(59)]
    edges += [{"source": f"O-{i}", "behavior": "oor", "target": f"C-{i % 60}"}
              for i in range(240)]
    m = NavMap.model_validate({"id": "big", "nodes": nodes, "edges": edges})
    lay = layout_map(m)
    assert not overlaps(lay)
    assert len([g for g in parse(render_svg(m)).iter(f"{SVG}g") if "node" in classes(g)]) == 300


@pytest.mark.parametrize("path", PLACE_BUNDLED, ids=[p.stem for p in PLACE_BUNDLED])
def test_bundled_maps_draw_as_floor_plans(path: Path) -> None:
    m = load_map(path)
    lay = layout_map(m)
    assert lay.from_coordinates and not overlaps(lay)
    corridors = {n.id for n in m.nodes if n.type == "corridor"}
    assert set(lay.bands) == corridors  # every corridor is drawn as a band


@pytest.mark.skipif(not DATA_MAPS, reason=f"no dataset maps under {DEFAULT_DATA_DIR}")
def test_no_dataset_map_has_overlapping_nodes() -> None:
    crowded = {p.stem: o for p in DATA_MAPS if (o := overlaps(layout_map(load_map(p))))}
    assert crowded == {}


@pytest.mark.parametrize(("name", "start", "plan"), [
    ("office-floor", "K-0", "oor cf lt cf ior"), ("lab-wing", "L-3", "ool chr cf ior"),
    ("two-corridors", "O-1", "ool lt rt iol")])
def test_route_badges_do_not_cover_node_labels(name: str, start: str, plan: str) -> None:
    from app.drawing.render import build_scene
    from app.drawing.shapes import Box

    m = load_map(Path(__file__).resolve().parents[1] / "maps" / f"{name}.json")
    scene = build_scene(m, plan_route(m, start, plan.split()))
    steps = next(g for g in scene.groups if g.attrs.get("data-route") == "steps")
    badges = [s for s in steps.shapes if isinstance(s, Box)]
    assert len(badges) == len(plan.split())
    for box in layout_map(m).boxes.values():
        for b in badges:
            assert not (abs(b.x + b.w / 2 - box.x) < (b.w + box.w) / 2 and
                        abs(b.y + b.h / 2 - box.y) < (b.h + box.h) / 2)


def test_a_badge_moves_off_a_label_when_a_nearby_spot_is_free() -> None:
    from app.drawing.geometry import Rect
    from app.drawing.overlay import Badges
    from app.drawing.shapes import Box

    label = Rect(0.0, 0.0, 40.0, 12.0)  # a landmark label right where the badge would go
    badges = Badges([], [label])
    badges.add((0.0, 0.0), "1", "cf", (0.0, -1.0))
    (placed,) = badges.placed
    assert not (abs(placed.x - label.x) < (placed.w + label.w) / 2
                and abs(placed.y - label.y) < (placed.h + label.h) / 2)
    assert abs(placed.x) + abs(placed.y) <= 42.0  # still by its edge
    assert isinstance(badges.shapes[0], Box)


def test_a_corridor_loops_landmarks_with_x_y_are_drawn_where_they_stand() -> None:
    """office-floor's C-0 runs east along y 0; each landmark of its loop gives x/y: its
    diamond sits at that x, north of the band for a point north of the line, and its
    name says the side as the band runs east."""
    m = load_map(Path(__file__).resolve().parents[1] / "maps" / "office-floor.json")
    lay = layout_map(m)
    (ax, ay), (bx, _) = lay.bands["C-0"]
    assert ax < bx
    loop = next(e for e in m.edges if e.source == e.target == "C-0")
    group = next(g for g in parse(render_svg(m)).iter(f"{SVG}g")
                 if "edge-loop" in classes(g) and g.get("data-source") == "C-0")
    diamonds = []
    for poly in group.iter(f"{SVG}polygon"):
        pts = [tuple(map(float, p.split(","))) for p in (poly.get("points") or "").split()]
        diamonds.append((sum(p[0] for p in pts) / 4, sum(p[1] for p in pts) / 4))
    assert len(diamonds) == len(loop.landmarks) == 5
    for lm in loop.landmarks:
        assert lm.xy is not None
        at = lay.at(*lm.xy)
        assert at is not None
        cx, cy = min(diamonds, key=lambda d: abs(d[0] - at[0]))
        assert abs(cx - at[0]) < 1.0 and (cy < ay) == (lm.xy[1] > 0), lm
    names = texts(group)
    assert names.count("vase\u00b7L") == 2 and "printer\u00b7R" in names
