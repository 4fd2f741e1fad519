"""Whether landmarks placed on the maps from the training instructions would mend plans.

    .venv/bin/python benchmarks/mined_marks.py --maps ../shared/data/behavioral-navigation/maps-fine
    .venv/bin/python benchmarks/mined_marks.py --maps DATA/maps-fine --at-least 3,5 --share 0.8

The dataset's maps carry no landmarks, so the rules that read the landmarks a map marks
(app/translator/landmark_marks.py) never apply to it. The training instructions still
say where landmarks stand: "pass the printer and take the next door on your left" puts a
printer on the gold route's last straight run, past the door on the left before the goal.
For each training instruction whose last sentence names no room and one landmark type,
this script follows the gold plan on the fine map and spreads one vote over the corridor
steps the sentence puts the landmark on:

- after it ("past", "after", or a door counted from it): the steps of the last run from
  the previous door on that side (the count's, for "the second door after") to the goal's;
- before it: the steps straight on from the goal's position up to the next door on that
  side;
- neither: the goal's door itself.

A place gets a mark where its votes reach ``--at-least`` and ``--share`` of the map and
word's best; the side is the one the sentence says the landmark is on, else the door's.
The dev split is then planned as served (named goals and landmark goals, the table the
model folder carries) on the maps with and without the marks, and scored as Table 3
scores.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from named_goals import plans, scored  # noqa: E402

from app.data.dataset import DEFAULT_DATA_DIR, Example, load_split  # noqa: E402
from app.graph.behavioral import BehavioralGraph  # noqa: E402
from app.maps.schema import LANDMARK_TYPES, NavMap  # noqa: E402
from app.refine.groups import POSITION  # noqa: E402
from app.translator.api import Translator  # noqa: E402
from app.translator.landmark_counts import DOOR_SIDES, OTHER_SIDE, Corridors, map_corridors  # noqa: E402
from app.translator.landmark_goals import asked, landmark_words  # noqa: E402
from app.translator.landmark_marks import Reading, landmark_key, reading  # noqa: E402
from app.translator.metrics import score_corpus  # noqa: E402
from app.translator.plans import PlanJob  # noqa: E402

Place = tuple[str, frozenset[str]]  # ("step", {two positions}) or ("door", {position, room})


def _position(node: str) -> str:
    m = POSITION.match(node)
    return f"{m['group']}@{m['pos']}" if m else node


def _steps(c: Corridors, last: str, side: str, said: Reading) -> list[tuple[str, str]]:
    """The directed corridor steps the sentence puts the landmark on (module docstring)."""
    steps, here = [], last
    if said.order == "before" and said.count is None:
        while (ahead := c.ahead.get(here)) is not None:
            steps.append((here, ahead))
            if c.doors.get((ahead, side)):
                break
            here = ahead
        return steps
    doors = 0
    while (behind := c.behind.get(here)) is not None:
        steps.append((behind, here))
        doors += len(c.doors.get((behind, side), ()))
        if doors >= max(said.count or 1, 1):
            break
        here = behind
    return steps


def votes(examples: list[Example], maps: dict[str, NavMap]
          ) -> dict[tuple[str, str], Counter[tuple[Place, tuple[str, str], str]]]:
    """(map, word) -> (place, a directed step through it, the side seen on it) -> votes."""
    out: defaultdict[tuple[str, str], Counter[tuple[Place, tuple[str, str], str]]] = \
        defaultdict(Counter)
    for e in examples:
        navmap = maps[e.map_id]
        words = landmark_words(e.instruction)
        said = reading(e.instruction)
        if (len(words) != 1 or not asked(PlanJob(navmap, e.start, e.instruction))
                or said.across or said.between or e.behaviors[-1:] == []
                or e.behaviors[-1] not in DOOR_SIDES):
            continue
        path = [e.start, *(step.target for step in e.plan)]  # fine nodes, as the reader lifts them
        side, word = DOOR_SIDES[e.behaviors[-1]], next(iter(words))
        c = map_corridors(navmap)
        if said.order is None and said.count is None:
            places = [(("door", frozenset((_position(path[-2]), path[-1]))), (path[-2], path[-1]))]
        else:
            places = [(("step", frozenset(map(_position, s))), s)
                      for s in _steps(c, path[-2], side, said)]
        for place, step in places:
            out[(e.map_id, word)][(place, step, said.seen_on(word) or side)] += 1 / len(places)
    return dict(out)


def marked_maps(maps: dict[str, NavMap], tally: dict, at_least: float, share: float
                ) -> tuple[dict[str, NavMap], int]:
    """``maps`` with a mark on both ways of each place chosen, and how many places."""
    docs = {k: m.model_dump(mode="json", exclude_none=True) for k, m in maps.items()}
    types = {landmark_key(t): t for t in LANDMARK_TYPES}
    chosen = 0
    for (map_id, word), counts in tally.items():
        by_place: Counter[Place] = Counter()
        for (place, _, _), v in counts.items():
            by_place[place] += v
        best = max(by_place.values())
        for place, v in by_place.items():
            if v < at_least or v < share * best or word not in types:
                continue
            chosen += 1
            (_, step, side), _ = max(((k, v) for k, v in counts.items() if k[0] == place),
                                     key=lambda kv: kv[1])
            for edge in docs[map_id]["edges"]:
                ends = (edge["source"], edge["target"])
                if {_position(n) for n in ends} != set(place[1]):
                    continue
                if place[0] == "step" and edge["behavior"] == "cf":  # both ways along
                    same = tuple(map(_position, ends)) == tuple(map(_position, step))
                    on = side if same else OTHER_SIDE[side]
                elif place[0] == "door" and edge["behavior"] in DOOR_SIDES:  # into the room
                    on = DOOR_SIDES[edge["behavior"]]
                else:
                    continue
                marks = edge.setdefault("landmarks", [])
                if all(m["type"] != types[word] for m in marks):
                    marks.append({"type": types[word], "side": on})
    return {k: NavMap.model_validate(d) for k, d in docs.items()}, chosen


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=ROOT / "model_store" / "default-fine")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    ap.add_argument("--maps", type=Path, required=True, help="the fine maps, DATA/maps-fine")
    ap.add_argument("--at-least", default="1.5,3,5", help="least votes for a mark (a list)")
    ap.add_argument("--share", type=float, default=0.5, help="least share of the best place")
    args = ap.parse_args(argv)
    train, maps = load_split(args.data, "train", maps_dir=args.maps)
    dev, _ = load_split(args.data, "dev", maps_dir=args.maps)
    tally = votes(train, maps)
    print(f"{sum(len(c) > 0 for c in tally.values())} (map, word) pairs voted on")
    translator = Translator.load(args.model)
    settings = [("no marks", maps, 0)] + [
        (f"at least {t}", *marked_maps(maps, tally, float(t), args.share))
        for t in args.at_least.split(",")]
    for label, these, chosen in settings:
        results, seconds = plans(translator, dev, these)
        graphs = {k: BehavioralGraph(m) for k, m in these.items()}
        s = score_corpus(scored(results, dev, graphs))
        print(f"{label:<14} places marked {chosen:4d}  dev EM {s.em:.2f}  F1 {s.f1:.2f}  "
              f"GM {s.gm:.2f}  ({seconds:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
