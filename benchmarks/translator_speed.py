"""In-process planning speed of a trained translator: plans per second, p50 and p99 latency.

    .venv/bin/python benchmarks/translator_speed.py                    # model_store/default
    .venv/bin/python benchmarks/translator_speed.py --model model_store/table3/ours-mask
    .venv/bin/python benchmarks/translator_speed.py --engine both   # eager torch, then ONNX
    .venv/bin/python benchmarks/translator_speed.py --model model_store/edge-pointer-fine \
        --map ../shared/data/behavioral-navigation/maps-fine/map20.json   # a fine map

It plans on the dataset's largest map (map20, 132 triplets) and on a generated
place-level map of 300 triplets, at batch 1 (one ``translator.plan`` call per
instruction) and batch 32 (``plan_batch``), first with a cold graph-encoding
cache (cleared before every call) and then warm (every start encoded before
timing). The instructions are written for the benchmark; the dataset is only
read for the map. ``--engine onnx`` (the service's default) times the decoding
stages exported to ONNX Runtime (edge-pointer models only); ``torch`` times them
eager; ``both`` times the two in one run, so that their ratio is measured under
the same load.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import DEFAULT_DATA_DIR  # noqa: E402
from app.maps.schema import NavMap  # noqa: E402
from app.maps.validate import load_map  # noqa: E402
from app.translator.api import PlanJob, Translator  # noqa: E402

INSTRUCTIONS = [
    "go out of the office and turn left, follow the corridor and enter the second room "
    "on your right",
    "exit the room, turn right and walk to the end of the hall, then turn left and go into "
    "the kitchen on the left",
    "leave the bathroom to the left, pass two doors, turn right at the intersection and "
    "enter the office on your left",
    "head out right, continue straight past the t intersection and stop at the third door "
    "on the right",
]


def generated_map(triplets: int, seed: int = 0) -> NavMap:
    """A place-level map of exactly ``triplets`` edges: corridors in a chain, rooms beside."""
    rng = random.Random(seed)
    nodes: list[dict[str, object]] = []
    edges: list[dict[str, object]] = []
    corridors = max(2, triplets // 40)
    for c in range(corridors):
        nodes.append({"id": f"C-{c}", "type": "corridor"})
        edges.append({"source": f"C-{c}", "behavior": "cf", "target": f"C-{c}"})
        if c:
            edges.append({"source": f"C-{c - 1}", "behavior": "lt", "target": f"C-{c}"})
            edges.append({"source": f"C-{c}", "behavior": "rt", "target": f"C-{c - 1}"})
    room = 0
    while len(edges) + 2 <= triplets:
        c = f"C-{rng.randrange(corridors)}"
        kind, prefix = rng.choice([("office", "O"), ("room", "R"), ("kitchen", "K")])
        rid = f"{prefix}-{room}"
        room += 1
        nodes.append({"id": rid, "type": kind})
        side = rng.choice("lr")
        edges.append({"source": rid, "behavior": f"oo{side}", "target": c})
        edges.append({"source": c, "behavior": f"io{'r' if side == 'l' else 'l'}",
                      "target": rid})
    if len(edges) < triplets:
        edges.append({"source": "C-1", "behavior": "sp", "target": "C-0"})
    return NavMap.model_validate({"id": f"generated-{triplets}", "nodes": nodes,
                                  "edges": edges})


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def measure(translator: Translator, navmap: NavMap, batch: int, repeats: int,
            warm: bool) -> dict[str, float]:
    starts = sorted(n.id for n in navmap.nodes if n.type != "corridor")
    requests = [PlanJob(navmap, starts[i % len(starts)], INSTRUCTIONS[i % len(INSTRUCTIONS)])
                for i in range(batch * repeats)]
    if warm:  # every (map, start) encoding cached before timing
        translator.plan_batch(requests[: min(len(requests), 64)])
    latencies = []
    t_all = time.perf_counter()
    for i in range(0, len(requests), batch):
        chunk = requests[i: i + batch]
        if not warm:  # every call encodes its graph afresh
            translator.clear_cache()
        t0 = time.perf_counter()
        if batch == 1:
            translator.plan(chunk[0].map, chunk[0].start, chunk[0].instruction)
        else:
            translator.plan_batch(chunk)
        latencies.append((time.perf_counter() - t0) * 1000)
    total = time.perf_counter() - t_all
    return {"p50_ms": statistics.median(latencies), "p99_ms": _percentile(latencies, 0.99),
            "plans_per_s": len(requests) / total}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "model_store" / "default"))
    parser.add_argument("--repeats", type=int, default=60, help="calls per setting")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    parser.add_argument("--engine", choices=("onnx", "torch", "both"), default="onnx")
    parser.add_argument("--map", action="append", type=Path, default=None,
                        help="plan on these map files instead (repeatable), e.g. "
                             "../shared/data/behavioral-navigation/maps-fine/map20.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.map:
        maps = [load_map(p) for p in args.map]
    else:
        maps = [generated_map(300)]
        big = DEFAULT_DATA_DIR / "maps" / "map20.json"
        if big.exists():
            maps.insert(0, load_map(big))
    engines = ("torch", "onnx") if args.engine == "both" else (args.engine,)
    for engine in engines:
        translator = Translator.load(args.model, compiled=engine == "onnx")
        print(f"model {translator.name} {translator.version}, engine {engine}, "
              f"torch threads {args.threads}")
        table(translator, maps, args.repeats)


def table(translator: Translator, maps: list[NavMap], repeats_1: int) -> None:
    print(f"{'map':<14} {'triplets':>8} {'batch':>5} {'cache':>5} {'p50 ms':>8} {'p99 ms':>8} "
          f"{'plans/s':>8}")
    for navmap in maps:
        for batch in (1, 32):
            repeats = repeats_1 if batch == 1 else max(3, repeats_1 // 8)
            for warm in (False, True):
                r = measure(translator, navmap, batch, repeats, warm)
                print(f"{navmap.id:<14} {len(navmap.edges):>8} {batch:>5} "
                      f"{'warm' if warm else 'cold':>5} {r['p50_ms']:>8.2f} {r['p99_ms']:>8.2f} "
                      f"{r['plans_per_s']:>8.1f}")


if __name__ == "__main__":
    main()
