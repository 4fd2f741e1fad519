"""Wall time of one ``navplan plan`` process, start to answer, with each engine.

    .venv/bin/python benchmarks/cli_start.py            # model_store/default, 7 runs each
    .venv/bin/python benchmarks/cli_start.py --words    # NumPy engine: unseen words

Each run is a fresh process, so this includes the interpreter start, every import and
loading the model: what a person waits for at a shell. The runs alternate between the
engines, so that both see the same load; the medians and their ratio are printed.

``--words`` times the NumPy engine three ways instead: the instruction in words the model
knows; the same with a word it has not seen, which needs the English word list and lemma
tables, read from their disk cache (app/text/lexicon.py); and that again with an empty
cache folder for every run, so that the tables are read from their packages.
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
UNSEEN = INSTRUCTION.replace("exit", "wander out of")  # "wander" is not in the vocabulary


def one_run(model: str, engine: str, instruction: str = INSTRUCTION,
            env: dict[str, str] | None = None) -> float:
    map_file = ROOT / "maps" / "office-floor.json"
    cmd = [str(NAVPLAN), "plan", "--model", model, "--map", str(map_file), "--start", "O-1",
           "--engine", engine, instruction]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def report(times: dict[str, list[float]], runs: int) -> None:
    for name, values in times.items():
        t = sorted(values)
        print(f"{name:<52} median {statistics.median(t):.2f} s  min {t[0]:.2f} s  "
              f"max {t[-1]:.2f} s  ({runs} runs)")


def words(model: str, runs: int) -> None:
    import os
    import tempfile

    cases = ("known words", "an unseen word, tables cached", "an unseen word, no cache")
    times: dict[str, list[float]] = {c: [] for c in cases}
    one_run(model, "numpy", UNSEEN)  # fills the cache and the file cache; not counted
    for _ in range(runs):
        times[cases[0]].append(one_run(model, "numpy"))
        times[cases[1]].append(one_run(model, "numpy", UNSEEN))
        with tempfile.TemporaryDirectory() as empty:
            env = {**os.environ, "NAVPLAN_CACHE_DIR": empty}
            times[cases[2]].append(one_run(model, "numpy", UNSEEN, env))
    report({f"navplan plan --engine numpy, {c}": v for c, v in times.items()}, runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "model_store" / "default"))
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--words", action="store_true",
                        help="time known against unseen words (NumPy engine)")
    args = parser.parse_args()
    if args.words:
        return words(args.model, args.runs)
    engines = ("numpy", "torch")
    times: dict[str, list[float]] = {e: [] for e in engines}
    one_run(args.model, "numpy")  # warm the file cache; not counted
    for _ in range(args.runs):
        for engine in engines:
            times[engine].append(one_run(args.model, engine))
    report({f"navplan plan --engine {e}": times[e] for e in engines}, args.runs)
    ratio = statistics.median(times["torch"]) / statistics.median(times["numpy"])
    print(f"torch / numpy: {ratio:.2f}x")


if __name__ == "__main__":
    main()
