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
