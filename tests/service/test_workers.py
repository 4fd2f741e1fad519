"""``navplan serve --workers N``: several processes on one port, and start-up failures."""

from __future__ import annotations

import json
import os
import socket
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import pytest
from prometheus_client.parser import text_string_to_metric_families

from service.helpers import floor
from service.processes import LIGHT_MODEL, serving, start, stop

pytestmark = pytest.mark.slow


def _workers_of(pid: int) -> list[int]:
    """The server processes a supervisor started (multiprocessing spawns them)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid and b"spawn_main" in cmdline:
            found.append(int(stat.parent.name))
    return found


def _scraped(url: str) -> dict[str, float]:
    """One scrape of ``/metrics`` as {sample with its labels: value}."""
    text = httpx.get(f"{url}/metrics", timeout=10).text
    return {f"{s.name}{sorted(s.labels.items())}": s.value
            for family in text_string_to_metric_families(text) for s in family.samples}


def _alive(pid: int) -> bool:
    return Path(f"/proc/{pid}").exists() and "(zombie)" not in Path(
        f"/proc/{pid}/status").read_text(errors="replace")


def test_two_workers_share_one_port_one_store_their_metrics_and_stop_on_sigterm(
        tmp_path: Path, bundled_dir: Path) -> None:
    args = ["--workers", "2", "--maps-dir", str(bundled_dir), "--model-dir", str(LIGHT_MODEL),
            "--db", str(tmp_path / "db.sqlite3")]
    with serving((args, {})) as (served,):
        workers = _workers_of(served.proc.pid)
        assert len(workers) == 2, workers
        url = served.url
        assert httpx.post(f"{url}/maps", json=floor("up"), timeout=10).status_code == 201

        def fresh_read(_: int) -> int:  # a new connection each: either worker may answer
            return httpx.get(f"{url}/maps/up", timeout=10).status_code

        def plan(_: int) -> int:
            body = {"map_id": "up", "start": "O-1", "instruction": "turn left"}
            return httpx.post(f"{url}/plan", json=body, timeout=30).status_code
        with ThreadPoolExecutor(8) as pool:
            assert list(pool.map(fresh_read, range(24))) == [200] * 24
            assert list(pool.map(plan, range(16))) == [200] * 16
        plans = ("navplan_http_requests_total"
                 "[('method', 'POST'), ('route', '/plan'), ('status', '200')]")
        scrapes = [_scraped(url) for _ in range(6)]  # a new connection each: both workers
        assert {s[plans] for s in scrapes} == {16.0}  # every scrape counts both processes
        assert {s["navplan_plan_inference_seconds_count[]"] for s in scrapes} == {16.0}
        maps = len(httpx.get(f"{url}/maps", timeout=10).json())
        assert {s["navplan_maps_loaded[]"] for s in scrapes} == {float(maps)}
        assert [k for k in scrapes[0] if k.startswith("navplan_model_info")] == [
            k for k in scrapes[-1] if k.startswith("navplan_model_info")] != []
        assert httpx.delete(f"{url}/maps/up", timeout=10).status_code == 204
        with ThreadPoolExecutor(8) as pool:
            assert list(pool.map(fresh_read, range(16))) == [404] * 16
        assert stop(served) == 0
        assert not [pid for pid in workers if _alive(pid)]


def test_a_worker_that_cannot_start_stops_the_rest_with_exit_3(
        tmp_path: Path, bundled_dir: Path) -> None:
    (bundled_dir / "broken.json").write_text(json.dumps({"id": "broken", "nodes": []}))
    served = start(["--workers", "2", "--maps-dir", str(bundled_dir),
                    "--model-dir", str(LIGHT_MODEL), "--db", str(tmp_path / "db.sqlite3")], {})
    assert served.proc.wait(120) == 3, served.output()[-3000:]


def test_a_corrupt_sqlite_file_is_one_line_and_exit_3(tmp_path: Path) -> None:
    db = tmp_path / "broken.sqlite3"
    db.write_bytes(b"not a database" * 200)
    served = start(["--workers", "2", "--db", str(db)], {})
    assert served.proc.wait(60) == 3
    out = served.output().strip()
    assert out == (f"navplan serve: NAVPLAN_DB_PATH={db}: cannot open the SQLite map store: "
                   "file is not a database")


def test_an_unreachable_database_url_is_one_line_without_the_password() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    served = start([], {"NAVPLAN_DATABASE_URL": f"postgresql://navplan:s3cret@127.0.0.1:{port}/m"})
    assert served.proc.wait(60) == 3
    out = served.output().strip()
    assert out.startswith(f"navplan serve: NAVPLAN_DATABASE_URL=postgresql://navplan@127.0.0.1:"
                          f"{port}/m: cannot open the PostgreSQL map store: ")
    assert "\n" not in out and "s3cret" not in out and "Traceback" not in out


def test_the_metrics_directory_is_a_fresh_temporary_one_unless_given(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from app.cli.serve import _metrics_dir
    from app.service.metrics import MULTIPROCESS_DIR

    monkeypatch.delenv(MULTIPROCESS_DIR, raising=False)
    with _metrics_dir() as made:
        assert made.is_dir() and os.environ[MULTIPROCESS_DIR] == str(made)
        (made / "counter_1.db").write_bytes(b"x")
    assert not made.exists() and MULTIPROCESS_DIR not in os.environ
    given = tmp_path / "metrics"
    given.mkdir()
    (given / "counter_7.db").write_bytes(b"an earlier run's counts")
    (given / "notes.txt").write_text("not prometheus_client's")
    monkeypatch.setenv(MULTIPROCESS_DIR, str(given))
    with _metrics_dir() as used:
        assert used == given and not list(given.glob("*.db"))
    assert (given / "notes.txt").exists() and os.environ[MULTIPROCESS_DIR] == str(given)
