"""Wall time of one ``navplan plan`` process, start to answer, with each engine.

    .venv/bin/python benchmarks/cli_start.py            # model_store/default, 7 runs each

Each run is a fresh process, so this includes the interpreter start, every import and
loading the model: what a person waits for at a shell. The runs alternate between the
engines, so that both see the same load; the medians and their ratio are printed.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NAVPLAN = Path(sys.executable).with_name("navplan")
INSTRUCTION = "exit the office and turn left, then enter the second door on the right"


def one_run(model: str, engine: str) -> float:
    map_file = ROOT / "maps" / "office-floor.json"
    cmd = [str(NAVPLAN), "plan", "--model", model, "--map", str(map_file), "--start", "O-1",
           "--engine", engine, INSTRUCTION]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "model_store" / "default"))
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    engines = ("numpy", "torch")
    times: dict[str, list[float]] = {e: [] for e in engines}
    one_run(args.model, "numpy")  # warm the file cache; not counted
    for _ in range(args.runs):
        for engine in engines:
            times[engine].append(one_run(args.model, engine))
    for engine in engines:
        t = sorted(times[engine])
        print(f"navplan plan --engine {engine:<5}  median {statistics.median(t):.2f} s  "
              f"min {t[0]:.2f} s  max {t[-1]:.2f} s  ({args.runs} runs)")
    ratio = statistics.median(times["torch"]) / statistics.median(times["numpy"])
    print(f"torch / numpy: {ratio:.2f}x")


if __name__ == "__main__":
    main()
