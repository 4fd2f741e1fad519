"""/docs and /redoc work offline: every script, style, icon and the spec come from here."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

# src="..." and href="...", the spec's url: '...' (Swagger UI) and spec-url="..." (ReDoc)
URL_ATTRS = re.compile(r"""(?:\bsrc|\bhref|spec-url)\s*=\s*["']([^"']+)["']|\burl:\s*'([^']+)'""")


def referenced(html: str) -> list[str]:
    return [a or b for a, b in URL_ATTRS.findall(html)]


@pytest.mark.parametrize(("page", "assets"), [
    ("/docs", {"swagger-ui-bundle.js", "swagger-ui.css", "favicon.svg", "openapi.json"}),
    ("/redoc", {"redoc.standalone.js", "favicon.svg", "openapi.json"})])
def test_doc_pages_reference_only_local_urls_that_answer(client: TestClient, page: str,
                                                         assets: set[str]) -> None:
    r = client.get(page)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    urls = referenced(r.text)
    assert {u.rsplit("/", 1)[-1] for u in urls} == assets, urls
    for url in urls:
        assert url.startswith("/") and not url.startswith("//"), url
        asset = client.get(url)
        assert asset.status_code == 200 and len(asset.content) > 100, url
    assert "http://" not in r.text and "https://" not in r.text
    policy = r.headers["content-security-policy"]
    assert "default-src 'self'" in policy and "https:" not in policy
    assert "fonts.googleapis" not in r.text


def test_doc_assets_have_their_types(client: TestClient) -> None:
    types = {"swagger-ui-bundle.js": "javascript", "swagger-ui.css": "text/css",
             "redoc.standalone.js": "javascript"}
    for name, kind in types.items():
        r = client.get(f"/docs-assets/{name}")
        assert r.status_code == 200 and kind in r.headers["content-type"], name
    assert client.get("/docs-assets/nothing.js").status_code == 404


def test_the_oauth2_redirect_page_and_the_spec_are_served(client: TestClient) -> None:
    assert client.get("/docs/oauth2-redirect").status_code == 200
    spec = client.get("/openapi.json").json()
    assert "/docs" not in spec["paths"] and "/redoc" not in spec["paths"]
    assert "/plan" in spec["paths"]


def test_the_specs_descriptions_hold_no_doctests(client: TestClient) -> None:
    """A schema's description is its class's docstring: examples belong in the tests."""
    text = client.get("/openapi.json").text
    assert "Traceback" not in text and ">>>" not in text
