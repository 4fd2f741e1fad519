"""Load the planning service over loopback and report /plan throughput and latency.

    .venv/bin/python benchmarks/service_bench.py                      # starts its own service
    .venv/bin/python benchmarks/service_bench.py --compare inference=threads,batch
    .venv/bin/python benchmarks/service_bench.py --workers 1,2 --concurrency 32
    .venv/bin/python benchmarks/service_bench.py --stores sqlite,postgres \
        --database-url postgresql://postgres@127.0.0.1:5432/postgres
    .venv/bin/python benchmarks/service_bench.py --url http://127.0.0.1:8000
    .venv/bin/python benchmarks/service_bench.py --clients httpx,raw   # two load generators
    .venv/bin/python benchmarks/service_bench.py --attention on,off    # answers without the rows

The service runs on its own defaults (:class:`Settings`: one worker process,
the SQLite store, ...) except for what ``--workers``, ``--stores`` and
``--compare`` set; the report prints the defaults that shape throughput.
It uploads the dataset's largest map (map20: 132 triplets) with PUT, sends
/plan requests with that map's own instructions and starts from the dataset
at concurrency 1, 8 and 32 (async httpx; each level bounded in requests and
seconds), and sets the latencies beside the in-process ``translator.plan``
latency on the same requests, so that the HTTP overhead shows as a ratio.
The client shares the machine's cores with the server; the report gives the CPU
milliseconds each spent a request, from /proc: the server's event loop (each
process's main thread), its other threads (the plans) and the client, so that what a
request costs shows apart from how the machine's load drifted.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from loadgen import CLIENTS, cpu_seconds  # noqa: E402

from app.data.dataset import DEFAULT_DATA_DIR  # noqa: E402
from app.maps.validate import load_map  # noqa: E402
from app.service.settings import Settings  # noqa: E402

MAP_ID = "map20"


@dataclass(frozen=True)
class Level:
    concurrency: int
    requests: int
    seconds: float
    latencies_ms: list[float]
    errors: int
    client_cpu_s: float  # this process's CPU seconds over the level
    server_cpu_s: tuple[float, float] | None  # the service's (event loops, other threads)

    def cpu_ms(self, seconds: float | None) -> str:
        """CPU milliseconds a request, or a dash."""
        sent = len(self.latencies_ms) + self.errors
        return "-" if seconds is None or not sent else f"{1e3 * seconds / sent:.2f}"

    @property
    def server_loop_s(self) -> float | None:
        return None if self.server_cpu_s is None else self.server_cpu_s[0]

    @property
    def server_threads_s(self) -> float | None:
        return None if self.server_cpu_s is None else self.server_cpu_s[1]

    @property
    def throughput(self) -> float:
        return len(self.latencies_ms) / self.seconds if self.seconds else 0.0


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))]


def workload(data_dir: Path, limit: int) -> list[tuple[str, str]]:
    """(start, instruction) pairs of the map, read from the dataset's split files."""
    if not (data_dir / "dev.map").is_file():
        raise SystemExit(f"service_bench: no dataset split files in {data_dir} (--data)")
    pairs: list[tuple[str, str]] = []
    for split in ("dev", "train"):
        maps = (data_dir / f"{split}.map").read_text(encoding="utf-8").splitlines()
        texts = (data_dir / f"{split}.instruction").read_text(encoding="utf-8").splitlines()
        answers = (data_dir / f"{split}.answer").read_text(encoding="utf-8").splitlines()
        for m, text, answer in zip(maps, texts, answers, strict=True):
            if m.strip() == MAP_ID and text.strip():
                pairs.append((answer.split()[0], text.strip()))
    if not pairs:
        raise SystemExit(f"no examples for {MAP_ID} in {data_dir}")
    return pairs[:limit]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class Setup:
    """One service configuration to start: NAVPLAN_* values and a label for the report."""

    env: dict[str, str]
    workers: int
    label: str


def _wait_ready(url: str, proc: subprocess.Popen[bytes], log: Path, workers: int) -> None:
    """Until every worker logged that its model is ready (each loads its own)."""
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            tail = log.read_text(encoding="utf-8", errors="replace")[-2000:]
            raise SystemExit(f"navplan serve exited during start-up ({proc.returncode}): {tail}")
        ready = log.read_text(encoding="utf-8", errors="replace").count('"model_ready"')
        if ready >= workers:
            try:
                if httpx.get(f"{url}/readyz", timeout=2).status_code == 200:
                    return
            except httpx.TransportError:
                pass
        time.sleep(0.2)
    raise SystemExit("service not ready after 180 s")


@contextmanager
def service(setup: Setup, model_dir: Path) -> Iterator[tuple[str, int | None]]:
    """``navplan serve`` on a free loopback port with a throwaway SQLite file (unless the
    setup names a database URL); its JSON logs go to a file, read for readiness. Yields
    the URL and the server's process id."""
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if not k.startswith("NAVPLAN_")}
        env.update(setup.env, NAVPLAN_WORKERS=str(setup.workers), NAVPLAN_LOG_LEVEL="info")
        cmd = [sys.executable, "-c", "from app.cli import main; main()", "serve",
               "--port", str(port), "--db", str(Path(tmp) / "bench.sqlite3"),
               "--model-dir", str(model_dir)]
        log = Path(tmp) / "serve.log"
        with log.open("wb") as out:
            proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=out,
                                    stderr=subprocess.STDOUT)
        url = f"http://127.0.0.1:{port}"
        try:
            _wait_ready(url, proc, log, setup.workers)
            yield url, proc.pid
        finally:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()


async def run_level(url: str, pairs: list[tuple[str, str]], concurrency: int,
                    max_requests: int, max_seconds: float, server: int | None,
                    client_kind: str = "httpx", extra: dict[str, object] | None = None
                    ) -> Level:
    """``concurrency`` workers, each with its own keep-alive connection (one client each:
    a shared httpx pool spends more CPU than the server at 32 connections); ``extra``
    joins every request's body."""
    latencies: list[float] = []
    errors = 0
    sent = 0

    def body(start: str, text: str) -> dict[str, object]:
        return {"map_id": MAP_ID, "start": start, "instruction": text, **(extra or {})}

    async with httpx.AsyncClient(base_url=url, timeout=30) as client:
        for start, text in pairs:  # warm the per-start caches
            await client.post("/plan", json=body(start, text))
    t_end = time.perf_counter() + max_seconds

    async def worker() -> None:
        nonlocal sent, errors
        async with CLIENTS[client_kind](url) as client:
            await client.post("/plan", body(*pairs[0]))  # warms the worker it landed on
            await ready.wait()
            while sent < max_requests and time.perf_counter() < t_end:
                start, text = pairs[sent % len(pairs)]
                sent += 1
                t0 = time.perf_counter()
                status = await client.post("/plan", body(start, text))
                if status == 200:
                    latencies.append((time.perf_counter() - t0) * 1000)
                else:
                    errors += 1

    ready = asyncio.Event()
    tasks = [asyncio.create_task(worker()) for _ in range(concurrency)]
    await asyncio.sleep(2.0)  # every client connected and warm
    t0, client0 = time.perf_counter(), time.process_time()
    server0 = cpu_seconds(server) if server is not None else None
    ready.set()
    await asyncio.gather(*tasks)
    elapsed = time.perf_counter() - t0
    server_cpu = None
    if server is not None and server0 is not None:
        (loop0, rest0), (loop1, rest1) = server0, cpu_seconds(server)
        server_cpu = (loop1 - loop0, rest1 - rest0)
    return Level(concurrency, sent, elapsed, latencies, errors, time.process_time() - client0,
                 server_cpu)


def model_folder(given: Path | None) -> Path:
    from app.service.inference import ModelNotFound, resolve_model_dir

    s = Settings()
    try:
        return resolve_model_dir(given or s.model_dir, s.model_store)
    except ModelNotFound as err:
        raise SystemExit(f"service_bench: {err}") from None


def in_process(pairs: list[tuple[str, str]], repeats: int, directory: Path, threads: int,
               maps_dir: Path) -> tuple[list[float], float, str]:
    """Latencies of ``translator.plan`` one at a time, and plans/s of ``plan_batch`` (32),
    loaded as the service loads it (``Settings.engine``); the label names the model and
    the median decoding steps of a plan (a fine map's plans take one per position)."""
    import torch

    from app.service.inference import load_translator, resolve_fine_model_dir
    from app.translator.api import PlanJob

    torch.set_num_threads(threads)
    s = Settings()  # the service's defaults: the model for fine maps beside the one given
    fine = resolve_fine_model_dir(s.fine_model_dir, s.model_store)
    translator = load_translator(directory, s.engine, fine, layout_twins=s.layout_twins,
                                 named_goals=s.named_goals, landmark_goals=s.landmark_goals)
    navmap = load_map(maps_dir / f"{MAP_ID}.json")
    steps = [translator.plan(navmap, start, text).decode_steps  # the service's warm pass
             for start, text in pairs]
    lat = []
    for i in range(repeats):
        start, text = pairs[i % len(pairs)]
        t0 = time.perf_counter()
        translator.plan(navmap, start, text)
        lat.append((time.perf_counter() - t0) * 1000)
    batch = [PlanJob(navmap, s_, t_) for s_, t_ in (pairs * 32)[:32]]
    translator.plan_batch(batch)
    t0 = time.perf_counter()
    rounds = 5
    for _ in range(rounds):
        translator.plan_batch(batch)
    per_s = rounds * 32 / (time.perf_counter() - t0)
    beside = f", fine maps by {fine.name}" if fine is not None else ""
    return lat, per_s, (f"{translator.name}@{translator.version} from {directory.name}{beside}; "
                        f"median {statistics.median(steps):g} decoding steps a plan")


def upload(url: str, token: str | None, maps_dir: Path) -> None:
    doc = json.loads((maps_dir / f"{MAP_ID}.json").read_text(encoding="utf-8"))
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    r = httpx.put(f"{url}/maps/{MAP_ID}", json=doc, headers=headers, timeout=30)
    if r.status_code not in (200, 201):
        raise SystemExit(f"cannot upload {MAP_ID}: {r.status_code} {r.text[:300]}")
    triplets = r.json()["edges"]
    print(f"map {MAP_ID}: {triplets} triplets")


def report(title: str, levels: list[Level], base_p50: float) -> None:
    print(f"\n{title}")
    print(f"{'concurrency':>11} {'requests':>8} {'errors':>6} {'plans/s':>8} "
          f"{'p50 ms':>7} {'p99 ms':>7} {'p50 / in-process':>17} "
          f"{'CPU ms a request: event loop':>29} {'plans':>6} {'client':>6}")
    for lv in levels:
        p50 = pct(lv.latencies_ms, 50)
        print(f"{lv.concurrency:>11} {len(lv.latencies_ms):>8} {lv.errors:>6} "
              f"{lv.throughput:>8.1f} {p50:>7.2f} {pct(lv.latencies_ms, 99):>7.2f} "
              f"{p50 / base_p50:>16.2f}x {lv.cpu_ms(lv.server_loop_s):>29} "
              f"{lv.cpu_ms(lv.server_threads_s):>6} {lv.cpu_ms(lv.client_cpu_s):>6}")


def _arguments() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--url", help="a running service (default: start one per setup)")
    ap.add_argument("--workers", default="1",
                    help="server process counts to compare (comma-separated: 1,2)")
    ap.add_argument("--stores", default="sqlite",
                    help="map stores to compare (comma-separated: sqlite,postgres)")
    ap.add_argument("--database-url", help="PostgreSQL for --stores postgres")
    ap.add_argument("--compare", action="append", default=[], metavar="SETTING=V1,V2",
                    help="a service setting to compare, by its Settings name (repeatable): "
                    "inference=threads,batch")
    ap.add_argument("--concurrency", default="1,8,32")
    ap.add_argument("--clients", default="httpx",
                    help="load generators to compare (comma-separated: httpx,raw); raw is a "
                    "bare asyncio HTTP/1.1 client that leaves more of the cores to the server")
    ap.add_argument("--attention", default="on",
                    help="attention rows in the answers to compare (comma-separated: on,off); "
                    "off sends attention: false")
    ap.add_argument("--requests", type=int, default=400, help="most requests per level")
    ap.add_argument("--seconds", type=float, default=20.0, help="most seconds per level")
    ap.add_argument("--repeat", type=int, default=1,
                    help="rounds over every setup, in turn; prints the median plans/s")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    ap.add_argument("--maps", type=Path, help="the maps folder (default DATA/maps; "
                    "DATA/maps-fine plans on map20's fine version, 314 triplets)")
    ap.add_argument("--model-dir", type=Path, help="default: the one model_store/default names")
    args = ap.parse_args()
    if "postgres" in args.stores.split(",") and not args.database_url:
        ap.error("--stores postgres needs --database-url postgresql://...")
    if set(args.attention.split(",")) - {"on", "off"}:
        ap.error(f"--attention {args.attention!r}: want on, off or on,off")
    unknown = set(args.clients.split(",")) - set(CLIENTS)
    if unknown:
        ap.error(f"--clients: {', '.join(sorted(unknown))}; want some of {', '.join(CLIENTS)}")
    args.compared = {}
    for item in args.compare:
        name, _, values = item.partition("=")
        if name not in Settings.model_fields or not values:
            ap.error(f"--compare {item!r}: want SETTING=V1,V2 with a setting of "
                     f"{', '.join(Settings.model_fields)}")
        args.compared[name] = values.split(",")
    return args


def setups(args: argparse.Namespace) -> list[Setup]:
    """Every combination of the compared options, each a service to start. What is not
    compared is left unset, so that the service runs on its own defaults."""
    found = []
    names = list(args.compared)
    for workers, store, *values in itertools.product(
            [int(w) for w in args.workers.split(",")], args.stores.split(","),
            *args.compared.values()):
        env = {f"NAVPLAN_{n.upper()}": v for n, v in zip(names, values, strict=True)}
        if store == "postgres":
            env["NAVPLAN_DATABASE_URL"] = args.database_url
        chosen = "".join(f", {n}={v}" for n, v in zip(names, values, strict=True))
        label = (f"{workers} worker process{'es' if workers > 1 else ''}, {store} store"
                 f"{chosen}; {_defaults(set(names))}")
        found.append(Setup(env, workers, label))
    return found


def _defaults(skip: set[str]) -> str:
    """The service's defaults that shape throughput, as the report prints them."""
    shown = ("inference", "engine", "worker_threads", "torch_threads",
             "max_batch_size")
    return "defaults: " + ", ".join(f"{n}={f.default}" for n, f in Settings.model_fields.items()
                                    if n in shown and n not in skip)


def main() -> None:
    args = _arguments()
    pairs = workload(args.data, 2000)
    maps_dir = args.maps or args.data / "maps"
    levels = [int(c) for c in args.concurrency.split(",")]

    directory = model_folder(args.model_dir)
    lat, batch_rate, model = in_process(pairs, min(args.requests, 300), directory,
                                        Settings().torch_threads, maps_dir)
    base = statistics.median(lat)
    print(f"model {model}, over {len(pairs)} (start, instruction) pairs on {MAP_ID}")
    print(f"in-process translator.plan: p50 {base:.2f} ms, p99 {pct(lat, 99):.2f} ms "
          f"({1000 / base:.0f} plans/s one at a time); plan_batch(32): {batch_rate:.0f} plans/s")

    token = os.environ.get("NAVPLAN_API_TOKEN")
    targets: list[tuple[str, Setup | None]] = (
        [(args.url, None)] if args.url else [(s.label, s) for s in setups(args)])
    rates: dict[str, list[float]] = {}
    for round_ in range(args.repeat):  # rounds take turns, so that load drifts hit every setup
        for label, setup in targets:
            ctx = service(setup, directory) if setup is not None else _given(label)
            with ctx as (live, pid):
                upload(live, token, maps_dir)
                for kind, attention in itertools.product(args.clients.split(","),
                                                         args.attention.split(",")):
                    extra = {} if attention == "on" else {"attention": False}
                    results = [asyncio.run(run_level(live, pairs, c, args.requests,
                                                     args.seconds, pid, kind, extra))
                               for c in levels]
                    title = f"{label}, {kind} client" + (
                        "" if attention == "on" else ", attention off")
                    report(f"HTTP /plan, {title}" + (f" (round {round_ + 1})"
                                                      if args.repeat > 1 else ""),
                           results, base)
                    for lv in results:
                        rates.setdefault(f"concurrency {lv.concurrency:>2}, {title}",
                                         []).append(lv.throughput)
    if args.repeat > 1:
        print(f"\nplans/s over {args.repeat} rounds (median first)")
        for key, values in rates.items():
            print(f"{statistics.median(values):8.1f}  "
                  f"[{' '.join(f'{v:.1f}' for v in values)}]  {key}")


@contextmanager
def _given(url: str) -> Iterator[tuple[str, int | None]]:
    yield url.rstrip("/"), None


if __name__ == "__main__":
    main()
