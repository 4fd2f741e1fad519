"""The web page in a real browser: Debian's chromium driven by Playwright (no download)."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from fastapi import FastAPI

from service.doubles import FirstValidPlannerDouble
from service.helpers import live_server

CHROMIUM = Path("/usr/bin/chromium")
# Offline but for loopback: a page that needed another host would show it here.
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run",
        "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1"]
BUNDLED = Path(__file__).resolve().parents[2] / "maps"

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists() and shutil.which("chromium") is None,
    reason="chromium is not installed (.ci/run installs it with apt-get install chromium)")


@contextmanager
def browse(app: FastAPI) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with live_server(app) as url, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            pg = browser.new_page(viewport={"width": 1400, "height": 900})
            pg.set_default_timeout(10_000)
            pg.goto(url)
            yield pg
        finally:
            browser.close()


@pytest.fixture
def page(make_app: Callable[..., FastAPI]) -> Iterator[object]:
    with browse(make_app()) as pg:
        yield pg


@pytest.fixture
def long_plans(make_app: Callable[..., FastAPI]) -> Iterator[Any]:
    """The bundled floor plans, and plans of up to 10 steps."""
    with browse(make_app(FirstValidPlannerDouble(steps=10), maps_dir=BUNDLED)) as pg:
        yield pg


def plan_on(page: Any, map_id: str, start: str) -> None:
    page.wait_for_selector(f'#map-list button[data-map-id="{map_id}"]')
    page.click(f'#map-list button[data-map-id="{map_id}"]')
    page.wait_for_selector(f'#drawing g.node[data-node-id="{start}"]')
    page.click(f'#drawing g.node[data-node-id="{start}"]')
    page.fill("#instruction", "go out, follow the corridor and cross the hall")
    page.click("#plan-button")
    page.wait_for_selector("#results:not([hidden])")
    page.wait_for_selector("#drawing g.route[data-route=steps]")


def test_pick_map_and_start_then_plan_shows_the_route(page) -> None:  # type: ignore[no-untyped-def]
    page.wait_for_selector('#map-list button[data-map-id="test-floor"]')
    page.click('#map-list button[data-map-id="test-floor"]')
    page.wait_for_selector('#drawing g.node[data-node-id="O-1"]')
    assert page.locator("#drawing g.route[data-route=line]").count() == 0
    assert page.is_disabled("#plan-button")
    assert page.is_hidden("#results") and page.is_hidden("#start-chip")
    page.click('#drawing g.node[data-node-id="O-1"]')
    page.wait_for_selector("#start-chip:not([hidden])")
    assert "O-1" in page.inner_text("#start-label")
    page.fill("#instruction", "go out of the office and take the door on the right")
    page.click("#plan-button")
    page.wait_for_selector("#drawing g.route[data-route=line]")
    page.wait_for_selector("#results:not([hidden])")
    steps = page.locator("#route li").all_inner_texts()
    assert len(steps) == 4 and "oor" in steps[1] and "ior" in steps[3]  # start + 3 behaviors
    assert page.get_attribute("#drawing svg", "data-goal") == "O-2"
    assert page.locator("#heatmap rect.cell").count() == 4 * 8  # 4 steps x 8 triplets
    assert page.is_visible("#heat-kind") and page.input_value("#heat-kind") == "choices"
    assert "likely" in page.inner_text("#heat-hint")
    cell = page.locator("#heatmap rect.cell title").nth(3)  # the first triplet's stop step
    stop_cell = cell.text_content() or ""
    assert "stop" in stop_cell and stop_cell.endswith("0.000")  # the double's stop row
    page.select_option("#heat-kind", "weights")
    assert "attention" in page.inner_text("#heat-hint")
    assert (cell.text_content() or "").endswith("0.125")  # 1/8 at stop, the double's
    assert page.locator("#status.ready").count() == 1
    assert "first-valid-test-double@0" in page.inner_text("#route-meta")  # who planned it


def test_bad_instruction_shows_the_error(page) -> None:  # type: ignore[no-untyped-def]
    page.wait_for_selector('#drawing g.node[data-node-id="K-1"]')
    page.click('#drawing g.node[data-node-id="K-1"]')
    page.fill("#instruction", "x" * 10)
    page.evaluate("document.getElementById('instruction').value = '   '")
    page.click("#plan-button")
    page.wait_for_selector("#message:not([hidden])")
    assert "instruction" in page.inner_text("#message").lower()
    assert page.locator("#drawing g.route[data-route=line]").count() == 0


def test_driven_routes_are_listed_added_saved_from_a_plan_and_removed(page) -> None:  # type: ignore[no-untyped-def]
    from service.helpers import floor

    base = page.url.rstrip("/")
    assert page.request.post(f"{base}/maps", data=floor("floor-r")).status == 201
    page.reload()
    page.click('#map-list button[data-map-id="floor-r"]')
    page.wait_for_selector("#driven:not([hidden])")
    assert page.inner_text("#driven-count") == "0" and page.is_visible("#driven-form")
    page.fill("#driven-plans", "O-1 oor C-1 lt C-2 iol K-1\n\n  O-1   oor C-1 iol K-1 ")
    page.click("#driven-form button[type=submit]")
    page.wait_for_selector("#message:not([hidden]) li")
    problems = page.locator("#message li").all_inner_texts()  # the second route cannot run
    assert problems == ["routes[1].plan: step 2 (C-1 iol K-1) is not an edge of the map"]
    assert page.inner_text("#driven-count") == "0"  # nothing was added
    page.fill("#driven-plans", "O-1 oor C-1 lt C-2 iol K-1")
    page.click("#driven-form button[type=submit]")
    page.wait_for_selector("#driven-list li")
    assert page.inner_text("#driven-count") == "1" and page.input_value("#driven-plans") == ""
    assert "1 routes" in page.inner_text('#map-list button[data-map-id="floor-r"]')
    assert page.is_hidden("#keep-route")  # nothing planned yet
    page.click('#drawing g.node[data-node-id="O-1"]')
    page.fill("#instruction", "go out of the office and take the door on the right")
    page.click("#plan-button")
    page.wait_for_selector("#keep-route:not([hidden])")
    page.click("#keep-route")
    page.wait_for_function("document.getElementById('driven-count').textContent === '2'")
    plans = page.locator("#driven-list code").all_inner_texts()
    assert plans == ["O-1 oor C-1 lt C-2 iol K-1", "O-1 oor C-1 cf C-1 ior O-2"]  # the plan shown
    words = "go out of the office and take the door on the right"
    assert page.locator("#driven-list .words").all_inner_texts() == [words]  # saved with it
    page.click('#driven-list button[aria-label="remove route 1"]')
    page.wait_for_function("document.getElementById('driven-count').textContent === '1'")
    assert page.locator("#driven-list code").all_inner_texts() == ["O-1 oor C-1 cf C-1 ior O-2"]
    stored = page.request.get(f"{base}/maps/floor-r").json()["routes"]
    assert stored == [{"plan": "O-1 oor C-1 cf C-1 ior O-2", "instruction": words}]
    typed = "out to the left, then the kitchen door past the sofa"
    page.fill("#driven-plans", "O-1 oor C-1 lt C-2 iol K-1")
    page.fill("#driven-words", typed)
    page.click("#driven-form button[type=submit]")
    page.wait_for_function("document.getElementById('driven-count').textContent === '2'")
    assert page.input_value("#driven-words") == ""
    stored = page.request.get(f"{base}/maps/floor-r").json()["routes"]
    assert stored[1] == {"plan": "O-1 oor C-1 lt C-2 iol K-1", "instruction": typed}


def test_an_upload_shows_the_maps_warnings(page, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The test floor is drawn to scale, and a corridor loop's landmark gives no x/y: the
    map is stored, and the page shows the warning; with the landmark placed, none."""
    import json

    from service.helpers import floor

    marked, placed = floor("floor-u"), floor("floor-v")
    [loop] = [e for e in placed["edges"] if e["behavior"] == "cf" and e.get("landmarks")]
    for mark in loop["landmarks"]:
        mark.update(x=0.0, y=0.0)
    files = {tmp_path / "marked.json": marked, tmp_path / "placed.json": placed}
    for path, doc in files.items():
        path.write_text(json.dumps(doc), encoding="utf-8")
    page.click("details.upload summary")
    page.set_input_files("#upload-file", str(tmp_path / "marked.json"))
    button, side = (page.locator(q).bounding_box() for q in ("#upload-form button", ".sidebar"))
    assert button["x"] + button["width"] <= side["x"] + side["width"]  # the form fits its card
    page.click("#upload-form button[type=submit]")
    page.wait_for_function("document.getElementById('message').textContent"
                           ".includes('Uploaded floor-u')")  # once the list has it too
    assert page.locator('#map-list button[data-map-id="floor-u"]').count() == 1
    assert "with 1 warning:" in page.inner_text("#message")
    [warning] = page.locator("#message li").all_inner_texts()
    assert "corridor loop give no x/y" in warning
    page.set_input_files("#upload-file", str(tmp_path / "placed.json"))
    page.click("#upload-form button[type=submit]")
    page.wait_for_function("document.getElementById('message').textContent"
                           ".includes('Uploaded floor-v')")
    assert page.locator('#map-list button[data-map-id="floor-v"]').count() == 1
    assert page.locator("#message li").count() == 0


def test_bundled_maps_show_their_routes_read_only(page) -> None:  # type: ignore[no-untyped-def]
    page.wait_for_selector('#map-list button[data-map-id="test-floor"]')
    page.click('#map-list button[data-map-id="test-floor"]')
    page.wait_for_selector("#driven:not([hidden])")
    assert "read-only" in page.inner_text("#driven-hint")
    assert page.is_hidden("#driven-form") and page.locator("#driven-list .remove").count() == 0


def test_the_page_and_the_docs_have_a_favicon(page) -> None:  # type: ignore[no-untyped-def]
    base = page.url.rstrip("/")
    icon = page.get_attribute("link[rel=icon]", "href")
    r = page.request.get(f"{base}{icon}")
    assert r.status == 200 and r.headers["content-type"].startswith("image/svg+xml")
    assert b"<svg" in r.body()
    for doc in ("/docs", "/redoc"):
        page.goto(f"{base}{doc}")
        assert page.get_attribute("link[rel*=icon]", "href") == icon


def test_the_heatmap_shows_every_step_inside_its_card(long_plans) -> None:  # type: ignore[no-untyped-def]
    plan_on(long_plans, "lab-wing", "O-0")
    steps = len(long_plans.locator("#route li").all_inner_texts()) - 1
    assert steps == 10
    names = long_plans.locator("#heatmap text.step-name").all_text_contents()
    assert len(names) == steps + 1 and names[-1] == "stop"
    fit = long_plans.evaluate("""() => {
        const box = document.getElementById('heatmap'), b = box.getBoundingClientRect();
        const cells = [...box.querySelectorAll('rect.cell')].map(c => c.getBoundingClientRect());
        return { scrolls: box.scrollWidth > box.clientWidth,
                 outside: cells.filter(c => c.right > b.right + 0.5 || c.left < b.left).length };
    }""")
    assert fit == {"scrolls": False, "outside": 0}


BADGES_ON_LABELS = """() => {
    const meet = (a, b) => a.left < b.right && b.left < a.right && a.top < b.bottom
        && b.top < a.bottom;
    const box = (t) => [t.textContent, t.getBoundingClientRect()];
    const badges = [...document.querySelectorAll('#drawing g.route[data-route=steps] text')];
    const labels = [...document.querySelectorAll('#drawing g.edge text, #drawing g.node text')];
    return badges.map(box).flatMap(([b, r]) => labels.map(box).filter(([, q]) => meet(r, q))
        .map(([l]) => `${b} covers ${l}`));
}"""


def test_step_badges_keep_off_the_maps_labels(long_plans) -> None:  # type: ignore[no-untyped-def]
    for map_id, start in (("lab-wing", "O-0"), ("lab-wing", "O-1"), ("office-floor", "K-0")):
        plan_on(long_plans, map_id, start)
        assert long_plans.locator("#drawing g.route[data-route=steps] text").count() >= 4
        assert long_plans.evaluate(BADGES_ON_LABELS) == [], (map_id, start)


def test_an_error_clears_the_previous_route(page) -> None:  # type: ignore[no-untyped-def]
    plan_on(page, "test-floor", "O-1")
    assert page.locator("#drawing g.route[data-route=line]").count() == 1
    page.evaluate("document.getElementById('instruction').value = 'x'.repeat(2001)")
    page.click("#plan-button")  # the service answers 422: too long
    page.wait_for_selector("#message:not([hidden])")
    assert "instruction" in page.inner_text("#message")
    page.wait_for_function("!document.querySelector('#drawing g.route[data-route=steps]')")
    assert page.locator("#drawing g.route[data-route=line]").count() == 0
    assert page.is_hidden("#results") and page.is_hidden("#keep-route")
    assert "O-1" in page.inner_text("#start-label")  # the start stays chosen
    assert page.locator('#drawing g.route[data-route=start][data-node-id="O-1"]').count() == 1


def test_docs_and_redoc_render_with_nothing_from_the_internet(page) -> None:  # type: ignore[no-untyped-def]
    base = page.url.rstrip("/")
    answered: list[str] = []
    failed: list[tuple[str, str]] = []
    page.on("response", lambda r: answered.append(r.url))
    page.on("requestfailed", lambda r: failed.append((r.url, r.failure or "")))
    page.goto(f"{base}/docs")
    page.wait_for_selector(".swagger-ui .info .title")
    assert "navplan" in page.inner_text(".swagger-ui .info .title")
    assert page.locator(".opblock-summary-path").count() >= 10
    page.goto(f"{base}/redoc")
    page.wait_for_selector("h1")
    assert "navplan" in page.inner_text("h1")
    page.wait_for_load_state("networkidle")
    assert answered and all(u.startswith((base, "blob:", "data:")) for u in answered), answered
    # ReDoc's footer asks its vendor for a logo: the page's CSP stops it in the browser.
    foreign = [(u, why) for u, why in failed if not u.startswith(base)]
    assert all(why == "csp" or "BLOCKED_BY_CSP" in why for _, why in foreign), foreign


BADGES_ON_NAMES = BADGES_ON_LABELS.replace(  # rooms and corridors: a landmark may be covered
    "#drawing g.edge text, #drawing g.node text",
    "#drawing g.node text, #drawing g.place-labels text")
ROOM_LABEL_HEIGHTS = """() => [...document.querySelectorAll(
    '#drawing g.node:not(.node-position) text')].map(t => t.getBoundingClientRect().height)"""


def test_a_fine_map_is_drawn_at_full_size_with_the_route_over_its_positions(long_plans) -> None:  # type: ignore[no-untyped-def]
    plan_on(long_plans, "office-floor-fine", "K-0")
    svg = "#drawing svg[data-granularity=fine-grained]"
    assert long_plans.locator(svg).count() == 1
    assert long_plans.locator("#drawing g.route[data-route=line]").count() == 1
    assert long_plans.locator("#drawing g.node.node-position").count() >= 20
    heights = long_plans.evaluate(ROOM_LABEL_HEIGHTS)
    assert heights and min(heights) >= 11.0  # the plan is not shrunk to fit the box
    assert long_plans.evaluate(BADGES_ON_NAMES) == []
    long_plans.click('#drawing g.node[data-node-id="C-0@2:E"]')  # a position is a start too
    long_plans.wait_for_selector("#start-chip:not([hidden])")
    assert "C-0 \u00b7 2 E" in long_plans.inner_text("#start-label")  # its place, read
