"""Whether counted doors ("the second door on your right") could hold plans on fine maps.

    .venv/bin/python benchmarks/ordinal_doors.py
    .venv/bin/python benchmarks/ordinal_doors.py --split train

Most of the default's wrong plans on fine dev maps are wrong only in their cf counts:
they enter a door before or after the gold one. Many last sentences count the door
("the third door on the left"), so a rule could hold a plan to the door it counts, as
named goals hold it to the room it names (app/translator/goals.py). That works only if
the gold plans agree with the count. For each example whose last sentence has an
ordinal (first to fifth) and then a side before the next comma, this script follows the
gold plan on the fine map. It counts the corridor positions with a door on that side
along the plan's last straight run, from the run's first position to the one it enters
from. It reports how often that count equals the ordinal, counting the first position
or not. No model is involved: it measures the data.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import DEFAULT_DATA_DIR, load_split  # noqa: E402
from app.graph.behavioral import BehavioralGraph  # noqa: E402
from app.translator.goals import last_sentence  # noqa: E402

ORDINALS = {"first": 1, "second": 2, "third": 3, "fourth": 4, "fifth": 5,
            "1st": 1, "2nd": 2, "3rd": 3, "4th": 4, "5th": 5}
COUNTED = re.compile(r"\b(" + "|".join(ORDINALS) + r")\b[^.,;]*?\b(left|right)\b", re.I)
ENTERS = {"left": frozenset({"il", "iol"}), "right": frozenset({"ir", "ior"})}


def last_run(graph: BehavioralGraph, start: str, behaviors: list[str]) -> list[str]:
    """The positions of the plan's last straight run: where its trailing cf steps begin,
    through the position its last behavior leaves from."""
    nodes = [start]
    for b in behaviors:
        nodes.append(graph.successors(nodes[-1], b)[0])  # one target on a fine map
    first = len(behaviors) - 1
    while first > 0 and behaviors[first - 1] == "cf":
        first -= 1
    return nodes[first: len(behaviors)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--split", default="dev")
    args = parser.parse_args(argv)
    examples, maps = load_split(args.data, args.split, maps_dir=args.data / "maps-fine")
    graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
    seen: Counter[str] = Counter()
    for e in examples:
        found = COUNTED.search(last_sentence(e.instruction))
        if found is None:
            continue
        wanted, side = ORDINALS[found.group(1).lower()], found.group(2).lower()
        graph = graphs[e.map_id]
        doors = [bool(graph.valid_behaviors(p) & ENTERS[side])
                 for p in last_run(graph, e.start, list(e.behaviors))]
        seen["counted"] += 1
        seen["enters on that side"] += e.behaviors[-1] in ENTERS[side]
        with_first, without = sum(doors) == wanted, sum(doors[1:]) == wanted
        seen["count agrees, first position counted"] += with_first
        seen["count agrees, first position not counted"] += without
        seen["count agrees either way"] += with_first or without
    n = seen["counted"]
    print(f"{args.split}: {len(examples)} examples; {n} last sentences count a door on a side")
    for key in ("enters on that side", "count agrees, first position counted",
                "count agrees, first position not counted", "count agrees either way"):
        print(f"  {key}: {seen[key]} ({100 * seen[key] / max(n, 1):.1f}%)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
