"""Two ``navplan serve`` replicas on one PostgreSQL database, as behind a load balancer."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service.helpers import floor, same_map
from service.processes import LIGHT_MODEL, serving

pytestmark = pytest.mark.slow


@pytest.fixture
def replicas(pg_url: str, bundled_dir: Path, tmp_path: Path) -> Iterator[tuple[str, str]]:
    """Two replicas on the database of ``pg_url``, each with a SQLite file of its own that
    it must not use (the URL selects PostgreSQL)."""
    env = {"NAVPLAN_DATABASE_URL": pg_url}
    configs = [(["--maps-dir", str(bundled_dir), "--model-dir", str(LIGHT_MODEL),
                 "--db", str(tmp_path / f"unused-{k}.sqlite3")], env) for k in range(2)]
    with serving(*configs) as (a, b):
        yield a.url, b.url
    assert not any(tmp_path.glob("unused-*"))


def _rows(pg_url: str) -> dict[str, str]:
    """The maps table of the replicas' database: id to etag."""
    import psycopg

    with psycopg.connect(pg_url) as conn:
        return {i: e for i, e in conn.execute("SELECT id, etag FROM maps").fetchall()}


def _etag(url: str, map_id: str) -> str:
    r = httpx.get(f"{url}/maps/{map_id}", timeout=10)
    assert r.status_code == 200, r.text
    return r.headers["etag"]


def test_each_replica_sees_the_others_writes(replicas: tuple[str, str], pg_url: str) -> None:
    a, b = replicas
    assert httpx.post(f"{a}/maps", json=floor("shared"), timeout=10).status_code == 201
    assert _rows(pg_url) == {"shared": _etag(a, "shared").strip('"')}
    assert same_map(httpx.get(f"{b}/maps/shared").json(), floor("shared"))
    assert _etag(a, "shared") == _etag(b, "shared")
    assert httpx.post(f"{b}/maps", json=floor("shared"), timeout=10).status_code == 409

    renamed = floor("shared")
    renamed["nodes"][0]["name"] = "renamed on b"
    assert httpx.put(f"{b}/maps/shared", json=renamed, timeout=10).status_code == 200
    assert same_map(httpx.get(f"{a}/maps/shared").json(), renamed)  # a's cached copy is stale

    route = {"plan": "O-1 oor C-1 lt C-2 iol K-1"}
    r = httpx.post(f"{a}/maps/shared/routes", json={"routes": [route]}, timeout=10)
    assert r.status_code == 200, r.text
    assert httpx.get(f"{b}/maps/shared").json()["routes"] == [route]
    old = r.json()["etag"]
    stale = httpx.post(f"{b}/maps/shared/routes", json={"routes": [route]}, timeout=10,
                       headers={"If-Match": f'"{old}"'})
    assert stale.status_code == 200  # b checks If-Match against the database, not a cache
    again = httpx.post(f"{a}/maps/shared/routes", json={"routes": [route]}, timeout=10,
                       headers={"If-Match": f'"{old}"'})
    assert again.status_code == 412

    plan = {"map_id": "shared", "start": "O-1", "instruction": "exit the office and turn left"}
    assert httpx.post(f"{b}/plan", json=plan, timeout=30).status_code == 200

    assert httpx.delete(f"{b}/maps/shared", timeout=10).status_code == 204
    assert httpx.get(f"{a}/maps/shared").status_code == 404
    assert httpx.post(f"{a}/plan", json=plan, timeout=30).status_code == 404
    assert [m["id"] for m in httpx.get(f"{a}/maps").json()] == ["test-floor"]


def _signed(map_id: str, tag: str) -> dict[str, Any]:
    doc = floor(map_id)
    doc["nodes"][0]["name"] = tag
    return doc


TAILS = ("ior O-2", "lt C-2 iol K-1", "lt C-2 rt C-1 ior O-2")


def _plan(k: int, i: int) -> str:
    """Writer k's i-th route: k corridor steps, then one of three ways on."""
    return f"O-1 oor C-1{' cf C-1' * k} {TAILS[i]}"


async def _writer(url: str, k: int) -> list[int]:
    """One client's writes: its own map (created, then replaced), routes on the shared one."""
    async with httpx.AsyncClient(base_url=url, timeout=30) as c:
        codes = [(await c.post("/maps", json=_signed(f"m-{k}", "first"))).status_code]
        for i in range(3):
            r = await c.post("/maps/hot/routes", json={"routes": [{"plan": _plan(k, i)}]})
            codes.append(r.status_code)
        put = await c.put(f"/maps/m-{k}", json=_signed(f"m-{k}", f"writer-{k}"))
        codes.append(put.status_code)
    return codes


def test_eight_writers_over_both_replicas_lose_nothing(replicas: tuple[str, str],
                                                       pg_url: str) -> None:
    a, b = replicas
    assert httpx.post(f"{a}/maps", json=floor("hot"), timeout=10).status_code == 201

    async def storm() -> list[list[int]]:
        return await asyncio.gather(*(_writer(replicas[k % 2], k) for k in range(8)))
    codes = asyncio.run(storm())
    assert codes == [[201, 200, 200, 200, 200]] * 8
    for url in (a, b):
        for k in range(8):
            got = httpx.get(f"{url}/maps/m-{k}", timeout=10).json()
            assert same_map(got, _signed(f"m-{k}", f"writer-{k}")), (url, k)
        routes = httpx.get(f"{url}/maps/hot", timeout=10).json()["routes"]
        expected = sorted(_plan(k, i) for k in range(8) for i in range(3))
        assert sorted(r["plan"] for r in routes) == expected, url
    assert _etag(a, "hot") == _etag(b, "hot")
    assert len(_rows(pg_url)) == 9
