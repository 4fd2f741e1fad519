"""The landmark sets (tests/landmarks/*.jsonl) in one table: each followed exactly with and
without landmark goals, on the fine twins and as the service plans the place-level maps.

    .venv/bin/python benchmarks/landmark_sets.py
    .venv/bin/python benchmarks/landmark_sets.py --sets tests/landmarks/landmarks-counted*.jsonl

Each of the four settings plans every set's items in one pass of
``benchmarks/detours.py``'s ``run`` (the same judging): ``--fine`` with the fine default,
and ``--as-served`` with the place-level default beside it; ``--no-landmark-goals`` for
the columns without (named goals stay on, as served).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from detours import (  # noqa: E402
    DEFAULT_FINE_MODEL,
    DEFAULT_MODEL,
    PLAN_KEY,
    Outcome,
    load_set,
    run,
)

SETTINGS = {  # column -> (fine twins, landmark goals)
    "fine, with": (True, True), "fine, without": (True, False),
    "as served, with": (False, True), "as served, without": (False, False)}


def outcomes(sets: dict[str, list[dict[str, str]]], maps: Path, fine: bool,
             landmark_goals: bool) -> dict[str, list[Outcome]]:
    """Every set's outcomes under one setting, planned in one pass."""
    items = [(name, it) for name, its in sets.items() for it in its
             if not fine or PLAN_KEY[True] in it]
    done = run(DEFAULT_FINE_MODEL if fine else DEFAULT_MODEL, [it for _, it in items], maps,
               fine=fine, fine_model=None if fine else DEFAULT_FINE_MODEL,
               landmark_goals=landmark_goals)
    by_set: dict[str, list[Outcome]] = {name: [] for name in sets}
    for (name, _), outcome in zip(items, done, strict=True):
        by_set[name].append(outcome)
    return by_set


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", type=Path, nargs="+",
                        default=sorted((ROOT / "tests" / "landmarks").glob("*.jsonl")))
    parser.add_argument("--maps", type=Path, default=ROOT / "maps")
    args = parser.parse_args(argv)
    sets = {path.stem: load_set(path) for path in args.sets}
    began = time.perf_counter()
    table = {column: outcomes(sets, args.maps, *setting)
             for column, setting in SETTINGS.items()}
    print("| set | items | " + " | ".join(SETTINGS) + " |")
    print("| --- | ---: |" + " ---: |" * len(SETTINGS))
    for name, items in sets.items():
        cells = [str(sum(o.exact for o in table[column][name])) for column in SETTINGS]
        print(f"| {name} | {len(items)} | " + " | ".join(cells) + " |")
    print(f"\nfollowed exactly; planned in {time.perf_counter() - began:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
