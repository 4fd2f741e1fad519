"""What a map's described routes buy: landmark goals from the instructions given in a building.

    .venv/bin/python benchmarks/described_routes.py \
        --model runs/fine/table3/edge-pointer-fine-chained/s1/heldout \
        --data runs/fine/data/heldout --split heldout --weights int8 \
        --maps ../shared/data/behavioral-navigation/maps-fine   # maps training never saw

A route driven on a map may carry the instruction given for it (``Route.instruction``);
the served plans then prefer, for a last sentence that names no room but a landmark, the
places such words led to on that map (app/translator/landmark_goals.py). This splits each
map's examples of the split in two halves (a seeded shuffle, app/data/driven.py), gives
the map up to N routes of the first half with their instructions, and scores the second
half as served (named goals and landmark goals on) for each N of ``--per-map``; the
scored half is the same for every N, so the figures compare directly. The model's own
table, if its folder has one, is used as well: on maps training never saw it knows
nothing.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from named_goals import model_folder, plans, scored  # noqa: E402

from app.data.dataset import DEFAULT_DATA_DIR, load_split  # noqa: E402
from app.data.driven import split_for_routes  # noqa: E402
from app.graph.behavioral import BehavioralGraph  # noqa: E402
from app.translator.api import Translator  # noqa: E402
from app.translator.landmark_goals import asked  # noqa: E402
from app.translator.metrics import score_corpus  # noqa: E402
from app.translator.plans import PlanJob  # noqa: E402
from app.translator.store.files import WEIGHTS_DTYPES  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=ROOT / "model_store" / "default-fine")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--split", default="dev")
    parser.add_argument("--maps", type=Path, default=None, help="default DATA/maps")
    parser.add_argument("--weights", choices=WEIGHTS_DTYPES, default="float16")
    parser.add_argument("--per-map", default="0,10,20,40,1000",
                        help="described routes a map is given, comma-separated")
    parser.add_argument("--seed", type=int, default=0, help="the halves' shuffle")
    args = parser.parse_args()
    examples, maps = load_split(args.data, args.split, maps_dir=args.maps)
    graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
    with tempfile.TemporaryDirectory() as scratch:
        translator = Translator.load(model_folder(args.model, Path(scratch), args.weights))
    half, _ = split_for_routes(examples, maps, per_map=0, seed=args.seed)
    n_asked = sum(asked(PlanJob(maps[e.map_id], e.start, e.instruction)) for e in half)
    table = translator.stored.landmark_goals
    print(f"model {translator.name}@{translator.version} (its own landmark goals: "
          f"{len(table.counts) if table else 0} maps); {args.split} of {args.data}: "
          f"{len(maps)} maps, {len(half)} examples "
          f"scored, {n_asked} of them asked about (a last sentence that names no room but "
          "a landmark)")
    print("routes a map  given  EM     GM     plans/s")
    for per_map in (int(x) for x in args.per_map.split(",")):
        scored_half, given = split_for_routes(examples, maps, per_map=per_map,
                                              seed=args.seed, described=True)
        results, seconds = plans(translator, scored_half, given)
        s = score_corpus(scored(results, scored_half, graphs))
        total = sum(len(m.routes or ()) for m in given.values())
        print(f"  {per_map:>10}  {total:>5}  {s.em:5.2f}  {s.gm:5.2f}  "
              f"{len(scored_half) / seconds:7.1f}")


if __name__ == "__main__":
    main()
