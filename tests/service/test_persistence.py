"""Uploaded maps survive a restart; SIGTERM lets the request in flight finish."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
from fastapi import FastAPI
from fastapi.testclient import TestClient

from service.helpers import floor, same_map, wait_ready


def test_upload_survives_an_app_restart(make_app: Callable[..., FastAPI]) -> None:
    with TestClient(make_app()) as c:
        wait_ready(c)
        assert c.post("/maps", json=floor("kept")).status_code == 201
    with TestClient(make_app()) as c:
        wait_ready(c)
        assert same_map(c.get("/maps/kept").json(), floor("kept"))
        r = c.post("/plan", json={"map_id": "kept", "start": "O-1", "instruction": "go"})
        assert r.status_code == 200


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def serve(tmp_path: Path, bundled_dir: Path) -> Iterator[tuple[subprocess.Popen[bytes], str]]:
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("NAVPLAN_")}
    cmd = [sys.executable, "-c", "from app.cli import main; main()", "serve",
           "--port", str(port), "--db", str(tmp_path / "db.sqlite3"),
           "--maps-dir", str(bundled_dir)]  # and the default model: a broken one stops it
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120  # the model loads (and compiles) before it listens
        while True:
            assert time.monotonic() < deadline, "the service did not start in 120 s"
            try:
                if httpx.get(f"{url}/healthz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.1)
            assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        yield proc, url
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)


def test_sigterm_finishes_the_request_in_flight_and_the_map_persists(
        tmp_path: Path, bundled_dir: Path) -> None:
    body = json.dumps(floor("in-flight")).encode()
    with serve(tmp_path, bundled_dir) as (proc, url):
        port = int(url.rsplit(":", 1)[1])
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            head = (f"POST /maps HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json"
                    f"\r\nContent-Length: {len(body)}\r\n\r\n").encode()
            sock.sendall(head + body[:40])  # the request is now in flight
            time.sleep(0.3)
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.5)
            assert proc.poll() is None, "exited with a request in flight"
            sock.sendall(body[40:])
            answer = sock.recv(65536).decode()
        assert answer.startswith("HTTP/1.1 201"), answer
        assert proc.wait(15) == 0
        logs = proc.stdout.read().decode() if proc.stdout else ""
        lines = [json.loads(x) for x in logs.splitlines() if x.startswith("{")]
        assert any(x.get("event") == "request" and x.get("status") == 201 for x in lines), logs
    with serve(tmp_path, bundled_dir) as (proc, url):
        r = httpx.get(f"{url}/maps/in-flight", timeout=5)
        assert r.status_code == 200 and same_map(r.json(), floor("in-flight"))
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(15) == 0
