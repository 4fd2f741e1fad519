"""The web page in a real browser: Debian's chromium driven by Playwright (no download)."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi import FastAPI

from service.helpers import live_server

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists() and shutil.which("chromium") is None,
    reason="chromium is not installed (.ci/run installs it with apt-get install chromium)")


@pytest.fixture
def page(make_app: Callable[..., FastAPI]) -> Iterator[object]:
    from playwright.sync_api import sync_playwright

    with live_server(make_app()) as url, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            pg = browser.new_page(viewport={"width": 1400, "height": 900})
            pg.set_default_timeout(10_000)
            pg.goto(url)
            yield pg
        finally:
            browser.close()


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
    page.click('#driven-list button[aria-label="remove route 1"]')
    page.wait_for_function("document.getElementById('driven-count').textContent === '1'")
    assert page.locator("#driven-list code").all_inner_texts() == ["O-1 oor C-1 cf C-1 ior O-2"]
    stored = page.request.get(f"{base}/maps/floor-r").json()["routes"]
    assert stored == [{"plan": "O-1 oor C-1 cf C-1 ior O-2"}]


def test_bundled_maps_show_their_routes_read_only(page) -> None:  # type: ignore[no-untyped-def]
    page.wait_for_selector('#map-list button[data-map-id="test-floor"]')
    page.click('#map-list button[data-map-id="test-floor"]')
    page.wait_for_selector("#driven:not([hidden])")
    assert "read-only" in page.inner_text("#driven-hint")
    assert page.is_hidden("#driven-form") and page.locator("#driven-list .remove").count() == 0
