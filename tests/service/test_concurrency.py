"""Parallel uploads, replacements and plans over a real server: nothing lost or corrupted."""

from __future__ import annotations

import asyncio
import sqlite3
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
from fastapi import FastAPI

from service.helpers import floor, live_server, same_map


def signed(map_id: str, tag: str) -> dict[str, Any]:
    doc = floor(map_id)
    doc["nodes"][0]["name"] = tag  # each writer's own signature
    return doc


async def _storm(url: str) -> tuple[list[httpx.Response], list[httpx.Response],
                                    list[httpx.Response], list[httpx.Response]]:
    limits = httpx.Limits(max_connections=32)
    async with httpx.AsyncClient(base_url=url, timeout=30, limits=limits) as c:
        uploads = [c.post("/maps", json=signed(f"m-{i}", f"writer-{i}")) for i in range(24)]
        dupes = [c.post("/maps", json=signed("dup", f"dup-{i}")) for i in range(6)]
        puts = [c.put("/maps/hot", json=signed("hot", f"put-{i}")) for i in range(8)]
        plans = [c.post("/plan", json={"map_id": "test-floor", "start": s, "instruction": "go"})
                 for s in ("O-1", "O-2", "K-1") * 8]
        everything = await asyncio.gather(*uploads, *dupes, *puts, *plans)
    a, b, c_ = len(uploads), len(dupes), len(puts)
    return (list(everything[:a]), list(everything[a:a + b]),
            list(everything[a + b:a + b + c_]), list(everything[a + b + c_:]))


def test_parallel_uploads_and_plans_lose_nothing(make_app: Callable[..., FastAPI],
                                                 tmp_path: Path) -> None:
    with live_server(make_app(worker_threads=2)) as url:
        uploads, dupes, puts, plans = asyncio.run(_storm(url))
        assert [r.status_code for r in uploads] == [201] * 24
        assert sorted(r.status_code for r in dupes) == [201] + [409] * 5
        assert sorted(r.status_code for r in puts) == [200] * 7 + [201]
        assert all(r.status_code == 200 for r in plans), [r.text for r in plans[:3]]
        assert {r.json()["path"][0] for r in plans} == {"O-1", "O-2", "K-1"}
        for i in range(24):
            got = httpx.get(f"{url}/maps/m-{i}").json()
            assert same_map(got, signed(f"m-{i}", f"writer-{i}")), i
        hot = httpx.get(f"{url}/maps/hot").json()
        assert any(same_map(hot, signed("hot", f"put-{i}")) for i in range(8))
        dup = httpx.get(f"{url}/maps/dup").json()
        winner = next(r for r in dupes if r.status_code == 201).json()["etag"]
        assert httpx.get(f"{url}/maps/dup").headers["etag"].strip('"') == winner
        assert any(same_map(dup, signed("dup", f"dup-{i}")) for i in range(6))
        assert len(httpx.get(f"{url}/maps").json()) == 24 + 2 + 1
    db = sqlite3.connect(tmp_path / "db.sqlite3")
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert db.execute("SELECT COUNT(*) FROM maps").fetchone()[0] == 26
