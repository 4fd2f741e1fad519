"""Whether a landmark word alone tells the goal on a map the training set has seen.

    .venv/bin/python benchmarks/landmark_goals.py \
        --maps ../shared/data/behavioral-navigation/maps-fine

The dataset's maps carry no landmarks, yet most instructions that name no room find
their door by one ("the door after the printer"). A map the training routes have seen
could learn where its landmarks are from them. The simplest such memory: for each map
(and start), the goal places of the training instructions whose last sentence mentions a
landmark type of the map schema. For every dev instruction whose last sentence names no
room but mentions a landmark, this prints how often the memory has seen the map (or the
start) with one of its landmark words, and how often its most frequent goal is the gold
place: the share a rule that picks goals by landmark words could reach at best.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import DEFAULT_DATA_DIR, load_split  # noqa: E402
from app.graph.behavioral import BehavioralGraph  # noqa: E402
from app.translator.goals import named_goal  # noqa: E402
from app.translator.landmark_goals import landmark_words  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--maps", type=Path, default=None, help="default DATA/maps")
    parser.add_argument("--split", default="dev")
    args = parser.parse_args()
    train, maps = load_split(args.data, "train", maps_dir=args.maps)
    scored, split_maps = load_split(args.data, args.split, maps_dir=args.maps)
    graphs = {k: BehavioralGraph(m) for k, m in {**maps, **split_maps}.items()}
    memory: dict[str, defaultdict[tuple[str, ...], Counter[str]]] = {
        "map and start": defaultdict(Counter), "map": defaultdict(Counter)}
    for e in train:
        goal = graphs[e.map_id].place(e.goal)
        for word in landmark_words(e.instruction):
            memory["map and start"][(e.map_id, e.start, word)][goal] += 1
            memory["map"][(e.map_id, word)][goal] += 1
    asked = [e for e in scored if landmark_words(e.instruction)
             and not named_goal(e.instruction, {n.id for n in split_maps[e.map_id].nodes})]
    print(f"{args.split}: {len(asked)} instructions whose last sentence names no room but "
          f"mentions a landmark (of {len(scored)})")
    for name, table in memory.items():
        seen = right = 0
        for e in asked:
            keys = [(e.map_id, e.start, w) if name == "map and start" else (e.map_id, w)
                    for w in landmark_words(e.instruction)]
            votes = sum((table[k] for k in keys if k in table), Counter())
            if votes:
                seen += 1
                right += votes.most_common(1)[0][0] == graphs[e.map_id].place(e.goal)
        print(f"  memory by {name}: has seen {seen}; its likeliest goal is the gold place for "
              f"{right} ({100 * right / max(len(asked), 1):.1f}% of all {len(asked)})")


if __name__ == "__main__":
    main()
