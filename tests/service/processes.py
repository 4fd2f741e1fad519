"""``navplan serve`` as real processes on free loopback ports, for replica and worker tests."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[2]
# A single edge-pointer member: the lightest real model to load in several processes.
LIGHT_MODEL = ROOT / "model_store" / "edge-pointer"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Served:
    proc: subprocess.Popen[bytes]
    url: str

    def output(self) -> str:
        """Everything the process wrote (once it has exited)."""
        out, _ = self.proc.communicate(timeout=10)
        return out.decode(errors="replace") if out else ""


def start(args: list[str], env: dict[str, str]) -> Served:
    """``navplan serve ARGS`` with only the ``NAVPLAN_*`` variables of ``env``."""
    port = free_port()
    clean = {k: v for k, v in os.environ.items() if not k.startswith("NAVPLAN_")}
    clean.update(NAVPLAN_LOG_LEVEL="warning", **env)
    cmd = [sys.executable, "-c", "from app.cli import main; main()", "serve",
           "--port", str(port), *args]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=clean, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    return Served(proc, f"http://127.0.0.1:{port}")


def wait_ready(served: Served, timeout_s: float = 120) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if served.proc.poll() is not None:
            raise AssertionError(f"navplan serve exited {served.proc.returncode}: "
                                 f"{served.output()[-3000:]}")
        try:
            if httpx.get(f"{served.url}/readyz", timeout=2).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"navplan serve not ready after {timeout_s}s")


def stop(served: Served, timeout_s: float = 30) -> int:
    """SIGTERM, then the exit code (killed if it does not end in time)."""
    if served.proc.poll() is None:
        served.proc.send_signal(signal.SIGTERM)
    try:
        return served.proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        served.proc.kill()
        served.proc.wait(10)
        raise AssertionError(f"navplan serve ignored SIGTERM for {timeout_s}s") from None


@contextmanager
def serving(*configs: tuple[list[str], dict[str, str]]) -> Iterator[list[Served]]:
    """Start every ``(args, env)`` at once, wait until all are ready, stop them all after."""
    with ExitStack() as stack:
        started = []
        for args, env in configs:
            served = start(args, env)
            stack.callback(stop, served)
            started.append(served)
        for served in started:
            wait_ready(served)
        yield started
