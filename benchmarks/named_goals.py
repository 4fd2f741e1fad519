"""What named goals change on the dataset: a model's plans with and without them.

    .venv/bin/python benchmarks/named_goals.py --model model_store/default-fine \
        --maps ../shared/data/behavioral-navigation/maps-fine
    .venv/bin/python benchmarks/named_goals.py --model model_store/default
    .venv/bin/python benchmarks/named_goals.py \
        --model runs/fine/table3/edge-pointer-fine-chained/s1/heldout \
        --data runs/fine/data/heldout --split heldout --weights int8  # unseen maps

Each example of the split is planned through ``Translator.plan_batch`` twice, with
``named_goals`` off (the model's own greedy plans, as Table 3 scores them) and on (the
service's default, app/translator/goals.py), and scored as Table 3 scores (EM on
behaviors; GM on the goal's place). The report gives both, how many instructions name a
room in their last sentence, how many plans missed it and were searched again, how many
plans changed, which of those became right or wrong, and how many plans are still wrong
and how many of those only in their cf counts. Last, the plans as served, wrong or right,
by whether the last sentence names a room and whether it mentions a landmark type of the
map schema ("the door after the printer"): the dataset's maps carry no landmarks, so no
plan can find a door by one. A finished training run's
folder is first saved as a model folder (its averaged weights where averaging kept them,
else its best epoch's; stored as ``--weights`` says: float16, or int8 as the fine-map
rows' folders keep them) in a temporary folder.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import DEFAULT_DATA_DIR, Example, load_split  # noqa: E402
from app.graph.behavioral import BehavioralGraph  # noqa: E402
from app.maps import NavMap  # noqa: E402
from app.maps.schema import LANDMARK_TYPES  # noqa: E402
from app.translator.api import Translator  # noqa: E402
from app.translator.goals import last_sentence, named_goal  # noqa: E402
from app.translator.metrics import CorpusItem, only_cf_counts_differ, score_corpus  # noqa: E402
from app.translator.plans import PlanJob, PlanResult  # noqa: E402
from app.translator.store.files import (  # noqa: E402
    WEIGHTS_DTYPES,
    is_model_folder,
    resolve_model_dir,
)
from app.translator.store.folder import save_model  # noqa: E402
from app.translator.training.members import load_member  # noqa: E402

LANDMARK = re.compile(r"\b(?:" + "|".join(LANDMARK_TYPES) + r"|t\.v)s?\b", re.IGNORECASE)


def model_folder(given: Path, scratch: Path, weights: str) -> Path:
    """``given`` if it is a model folder (or a pointer file that names one), else the
    finished run ``given`` saved as one."""
    if is_model_folder(given) or given.is_file():
        return resolve_model_dir(given)
    m = load_member(given)
    return save_model(scratch / "model", m.model, m.featurizer, m.model_config,
                      m.train_config, name=f"{given} ({m.weights})", weights_dtype=weights)


def plans(translator: Translator, examples: list[Example], maps: dict[str, NavMap],
          batch: int = 64) -> tuple[list[PlanResult], float]:
    began = time.perf_counter()
    out: list[PlanResult] = []
    for i in range(0, len(examples), batch):
        out += translator.plan_batch([PlanJob(maps[e.map_id], e.start, e.instruction)
                                      for e in examples[i: i + batch]])
    return out, time.perf_counter() - began


def scored(results: list[PlanResult], examples: list[Example],
           graphs: dict[str, BehavioralGraph]) -> list[CorpusItem]:
    return [CorpusItem(tuple(r.behaviors), tuple(e.behaviors),
                       frozenset([graphs[e.map_id].place(r.goal)]),
                       graphs[e.map_id].place(e.goal), True)
            for r, e in zip(results, examples, strict=True)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=ROOT / "model_store" / "default")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--split", default="dev")
    parser.add_argument("--maps", type=Path, default=None, help="default DATA/maps")
    parser.add_argument("--weights", choices=WEIGHTS_DTYPES, default="float16",
                        help="how a run's weights are stored before planning (float16; "
                             "int8 as the fine-map rows' folders keep them)")
    args = parser.parse_args(argv)
    examples, maps = load_split(args.data, args.split, maps_dir=args.maps)
    graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
    runs = {}
    with tempfile.TemporaryDirectory() as scratch:
        folder = model_folder(args.model, Path(scratch), args.weights)
        for on in (False, True):
            translator = Translator.load(folder, named_goals=on)
            runs[on] = plans(translator, examples, maps)
    print(f"model {translator.name}@{translator.version}, {args.split} of {args.data} "
          f"({len(examples)} examples, maps {args.maps or args.data / 'maps'})")
    rows = {on: scored(res, examples, graphs) for on, (res, _) in runs.items()}
    for on, items in rows.items():
        s = score_corpus(items)
        print(f"named goals {'on ' if on else 'off'}: EM {s.em:.2f}  F1 {s.f1:.2f}  "
              f"ED {s.ed:.3f}  GM {s.gm:.2f}  ({runs[on][1]:.1f} s)")
    named = [named_goal(e.instruction, {n.id for n in maps[e.map_id].nodes}) for e in examples]
    missed = sum(g is not None and r.goal != g for g, r in zip(named, runs[False][0],
                                                               strict=True))
    changed = [i for i, (a, b) in enumerate(zip(*(runs[o][0] for o in (False, True)),
                                                strict=True)) if a.path != b.path]
    fixed = sum(rows[True][i].pred == rows[True][i].gold for i in changed)
    broken = sum(rows[False][i].pred == rows[False][i].gold for i in changed)
    print(f"last sentence names a room on the map: {sum(g is not None for g in named)}; "
          f"the model's plan missed it: {missed}; plans changed: {len(changed)} "
          f"({fixed} became right, {broken} were right before)")
    wrong = [(r.pred, r.gold) for r in rows[True] if r.pred != r.gold]
    by_cf = sum(only_cf_counts_differ(p, g) for p, g in wrong)
    print(f"wrong with named goals: {len(wrong)}; of them wrong only in their cf counts: "
          f"{by_cf}")
    groups: dict[tuple[bool, bool], list[bool]] = {}
    for e, g, r in zip(examples, named, rows[True], strict=True):
        key = (g is not None, LANDMARK.search(last_sentence(e.instruction)) is not None)
        groups.setdefault(key, []).append(r.pred != r.gold)
    print("as served, by the last sentence: names a room / mentions a landmark: "
          "instructions, wrong")
    for (names, marks), wrongs in sorted(groups.items()):
        print(f"  {'yes' if names else 'no ':<3} / {'yes' if marks else 'no ':<3}  "
              f"{len(wrongs):5d}  {sum(wrongs):4d} ({100 * sum(wrongs) / len(wrongs):.1f}%)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
