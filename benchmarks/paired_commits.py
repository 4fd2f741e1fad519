"""Warm and cold in-process plan latency of two checkouts, measured in alternating rounds.

    git worktree add /tmp/base HEAD~1          # the commit to compare against
    .venv/bin/python benchmarks/paired_commits.py --base /tmp/base
    .venv/bin/python benchmarks/paired_commits.py --base /tmp/base --rounds 8 \
        --model model_store/edge-pointer-fine-averaged \
        --map ../shared/data/behavioral-navigation/maps-fine/map20.json

This machine's speed drifts by tens of percent within minutes, so one run of
``translator_speed.py`` per commit cannot show a change of 10-20%. Here each round
starts a fresh process for the base checkout and then one for this checkout; each
loads the same model folder (relative to its checkout), compiles it to ONNX
Runtime as the service does, and times ``translator.plan`` one request at a time
over every room of the map with the instructions of ``translator_speed.py``: cold
(the graph-encoding cache cleared before each call) and warm. The report gives
each round, the median of each side, and the median of the per-round ratios
(this / base), the figure to quote.
"""

from __future__ import annotations

import argparse
import ast
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MAP = ROOT.parent / "shared/data/behavioral-navigation/maps-fine/map20.json"


def instructions() -> list[str]:
    """``translator_speed.INSTRUCTIONS``, read from its source (importing it would import
    this checkout's ``app`` into the process that times the other one)."""
    tree = ast.parse((ROOT / "benchmarks" / "translator_speed.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "INSTRUCTIONS" for t in node.targets):
            return list(ast.literal_eval(node.value))
    raise SystemExit("translator_speed.py has no INSTRUCTIONS list")


def measure(root: Path, model: str, map_path: Path, texts: list[str], repeats: int
            ) -> dict[str, float]:
    """Medians in ms, timed in this process with the ``app`` package of ``root``."""
    sys.path.insert(0, str(root))
    import torch

    from app.maps.validate import load_map
    from app.translator.api import Translator

    torch.set_num_threads(1)
    navmap = load_map(map_path)
    translator = Translator.load(root / model, compiled=True)
    starts = sorted(n.id for n in navmap.nodes if n.type != "corridor")
    jobs = [(starts[i % len(starts)], texts[i % len(texts)]) for i in range(repeats)]
    for start, text in jobs:  # warm every (start, instruction) once
        translator.plan(navmap, start, text)
    out: dict[str, list[float]] = {"cold": [], "warm": []}
    for cache in ("warm", "cold"):  # warm first: a cold pass leaves the cache empty
        for start, text in jobs:
            if cache == "cold":
                translator.clear_cache()
            t0 = time.perf_counter()
            translator.plan(navmap, start, text)
            out[cache].append((time.perf_counter() - t0) * 1000)
    return {k: statistics.median(v) for k, v in out.items()}


def _child(root: Path, args: argparse.Namespace) -> dict[str, float]:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--measure", str(root),
           "--model", args.model, "--map", str(args.map), "--repeats", str(args.repeats)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"measuring {root} failed:\n{done.stderr[-2000:]}")
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", type=Path, help="the other checkout (e.g. a git worktree)")
    ap.add_argument("--model", default="model_store/edge-pointer-fine-averaged",
                    help="model folder, relative to each checkout")
    ap.add_argument("--map", type=Path, default=DEFAULT_MAP)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=120, help="timed plans per cache state")
    ap.add_argument("--measure", type=Path, help=argparse.SUPPRESS)  # the child's side
    args = ap.parse_args()
    if args.measure is not None:
        print(json.dumps(measure(args.measure, args.model, args.map, instructions(),
                                 args.repeats)))
        return
    if args.base is None or not (args.base / "app").is_dir():
        ap.error("--base must name another checkout of navplan (a folder with app/)")
    print(f"model {args.model}, map {args.map.name}; base {args.base.resolve()}, "
          f"this {ROOT}; {args.repeats} plans per cache state, one torch thread")
    rows: list[tuple[dict[str, float], dict[str, float]]] = []
    print(f"{'round':>5} {'base warm':>10} {'this warm':>10} {'base cold':>10} "
          f"{'this cold':>10}")
    for r in range(args.rounds):
        base, this = _child(args.base.resolve(), args), _child(ROOT, args)
        rows.append((base, this))
        print(f"{r + 1:>5} {base['warm']:>10.2f} {this['warm']:>10.2f} {base['cold']:>10.2f} "
              f"{this['cold']:>10.2f}")
    for cache in ("warm", "cold"):
        b = statistics.median(x[cache] for x, _ in rows)
        t = statistics.median(y[cache] for _, y in rows)
        ratio = statistics.median(y[cache] / x[cache] for x, y in rows)
        print(f"{cache}: base median {b:.2f} ms, this {t:.2f} ms; median of per-round ratios "
              f"this/base {ratio:.3f}")


if __name__ == "__main__":
    main()
