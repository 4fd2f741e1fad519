"""Wall time of one ``navplan plan`` process, start to answer.

    .venv/bin/python benchmarks/cli_start.py            # model_store/default, 7 runs each

Each run is a fresh process, so this includes the interpreter start, every import and
loading the model: what a person waits for at a shell. Three cases alternate, so that
they see the same load: the instruction in words the model knows; the same with a word
it has not seen, which needs the English word list and lemma tables, read from their
disk cache (app/text/lexicon.py); and that again with an empty cache folder for every
run, so that the tables are read from their packages.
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


def one_run(model: str, instruction: str = INSTRUCTION,
            env: dict[str, str] | None = None) -> float:
    map_file = ROOT / "maps" / "office-floor.json"
    cmd = [str(NAVPLAN), "plan", "--model", model, "--map", str(map_file), "--start", "O-1",
           instruction]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def report(times: dict[str, list[float]], runs: int) -> None:
    for name, values in times.items():
        t = sorted(values)
        print(f"{name:<52} median {statistics.median(t):.2f} s  min {t[0]:.2f} s  "
              f"max {t[-1]:.2f} s  ({runs} runs)")


def main() -> None:
    import os
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "model_store" / "default"))
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    cases = ("known words", "an unseen word, tables cached", "an unseen word, no cache")
    times: dict[str, list[float]] = {c: [] for c in cases}
    one_run(args.model, UNSEEN)  # fills the cache and the file cache; not counted
    for _ in range(args.runs):
        times[cases[0]].append(one_run(args.model))
        times[cases[1]].append(one_run(args.model, UNSEEN))
        with tempfile.TemporaryDirectory() as empty:
            env = {**os.environ, "NAVPLAN_CACHE_DIR": empty}
            times[cases[2]].append(one_run(args.model, UNSEEN, env))
    report({f"navplan plan, {c}": v for c, v in times.items()}, args.runs)


if __name__ == "__main__":
    main()
