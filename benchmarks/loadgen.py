"""The load generators ``service_bench.py`` drives, and the CPU a process tree spends.

Each generator is one keep-alive connection that posts JSON and returns the response's
status: ``httpx`` (the default) or ``raw``, a bare asyncio HTTP/1.1 client that spends
a fraction of httpx's CPU on the cores the server shares. :func:`cpu_seconds` reads
/proc, so that a report can say what a request cost the server and the client.
"""

from __future__ import annotations

import asyncio
import json
import os
from pathlib import Path
from urllib.parse import urlsplit

import httpx

__all__ = ["CLIENTS", "HttpxConnection", "RawConnection", "cpu_seconds"]


def cpu_seconds(pid: int) -> tuple[float, float]:
    """User and system CPU seconds of ``pid`` and its live descendants, from /proc: those of
    each process's main thread (a server's event loop) and those of the other threads."""
    ticks = os.sysconf("SC_CLK_TCK")
    main, rest, todo = 0.0, 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            for task in Path(f"/proc/{p}").joinpath("task").iterdir():
                fields = (task / "stat").read_text().rpartition(")")[2].split()
                seconds = (int(fields[11]) + int(fields[12])) / ticks  # utime, stime
                if task.name == str(p):
                    main += seconds
                else:
                    rest += seconds
                todo.extend(int(c) for c in (task / "children").read_text().split())
        except (FileNotFoundError, ProcessLookupError):
            continue
    return main, rest


class RawConnection:
    """One keep-alive HTTP/1.1 connection that posts JSON and reads each whole response
    (``--clients raw``): a load generator that spends less of the shared cores than httpx.
    It needs a Content-Length on every response, which the service always sends."""

    def __init__(self, url: str):
        parts = urlsplit(url)
        self.host, self.port = parts.hostname or "127.0.0.1", parts.port or 80
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def __aenter__(self) -> RawConnection:
        self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self.writer is not None:
            self.writer.close()
            await self.writer.wait_closed()

    async def post(self, path: str, body: dict[str, object]) -> int:
        """POST ``body`` as JSON; the response's status, its body read and dropped."""
        assert self.reader is not None and self.writer is not None
        data = json.dumps(body).encode()
        self.writer.write(f"POST {path} HTTP/1.1\r\nHost: {self.host}\r\nContent-Type: "
                          f"application/json\r\nContent-Length: {len(data)}\r\n\r\n"
                          .encode() + data)
        status = int((await self.reader.readline()).split()[1])
        length = None
        while (line := await self.reader.readline()) not in (b"\r\n", b""):
            name, _, value = line.partition(b":")
            if name.strip().lower() == b"content-length":
                length = int(value)
        if length is None:
            raise SystemExit("service_bench --clients raw: a response had no Content-Length")
        await self.reader.readexactly(length)
        return status


class HttpxConnection:
    """One keep-alive httpx connection (``--clients httpx``, the default)."""

    def __init__(self, url: str):
        limits = httpx.Limits(max_connections=1, max_keepalive_connections=1)
        self.client = httpx.AsyncClient(base_url=url, limits=limits, timeout=30)

    async def __aenter__(self) -> HttpxConnection:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.client.aclose()

    async def post(self, path: str, body: dict[str, object]) -> int:
        return (await self.client.post(path, json=body)).status_code


CLIENTS: dict[str, type[HttpxConnection] | type[RawConnection]] = {
    "httpx": HttpxConnection, "raw": RawConnection}
