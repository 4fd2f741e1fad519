"""What named goals and landmark goals change: a model's plans with and without them.

    .venv/bin/python benchmarks/named_goals.py --model model_store/default-fine \
        --maps ../shared/data/behavioral-navigation/maps-fine
    .venv/bin/python benchmarks/named_goals.py --model model_store/default
    .venv/bin/python benchmarks/named_goals.py \
        --model runs/fine/table3/edge-pointer-fine-chained/s1/heldout \
        --data runs/fine/data/heldout --split heldout --weights int8  # unseen maps

Each example of the split is planned through ``Translator.plan_batch`` two or three
times: with ``named_goals`` off (the model's own greedy plans, as Table 3 scores them), on
(app/translator/goals.py), and, where the folder has landmark goals, with them as well
(the service's default, app/translator/landmark_goals.py; ``--learn-landmarks SPLIT``
first gives the folder those of DATA's SPLIT). Each is scored as Table 3 scores (EM on
behaviors; GM on the goal's place). The report gives how many instructions name a room
in their last sentence, how many plans missed it, and how many plans each step changed,
which of those became right or wrong, and how many plans are still wrong as served and
how many of those only in their cf counts. Last, the plans as served, wrong or right, by
whether the last sentence names a room and whether it mentions a landmark type of the
map schema ("the door after the printer"): the dataset's maps carry no landmarks. A
finished training run's folder is first saved as a model folder (its averaged weights
where averaging kept them, else its best epoch's; stored as ``--weights`` says: float16,
or int8 as the fine-map rows' folders keep them) in a temporary folder.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import DEFAULT_DATA_DIR, Example, load_split  # noqa: E402
from app.graph.behavioral import BehavioralGraph  # noqa: E402
from app.maps import NavMap  # noqa: E402
from app.translator.api import Translator  # noqa: E402
from app.translator.goals import named_goal  # noqa: E402
from app.translator.landmark_goals import LandmarkGoals, landmark_words  # noqa: E402
from app.translator.metrics import CorpusItem, only_cf_counts_differ, score_corpus  # noqa: E402
from app.translator.plans import PlanJob, PlanResult  # noqa: E402
from app.translator.store.files import (  # noqa: E402
    WEIGHTS_DTYPES,
    is_model_folder,
    resolve_model_dir,
)
from app.translator.store.folder import repack_model, save_model  # noqa: E402
from app.translator.training.members import load_member  # noqa: E402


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


PASSES = {"own": {"named_goals": False, "landmark_goals": False},
          "named goals": {"named_goals": True, "landmark_goals": False},
          "served": {"named_goals": True, "landmark_goals": True}}


def changes(before: list[PlanResult], after: list[PlanResult], rows: dict[str, list[CorpusItem]],
            names: tuple[str, str]) -> str:
    changed = [i for i, (a, b) in enumerate(zip(before, after, strict=True)) if a.path != b.path]
    fixed = sum(rows[names[1]][i].pred == rows[names[1]][i].gold for i in changed)
    broken = sum(rows[names[0]][i].pred == rows[names[0]][i].gold for i in changed)
    return f"plans changed: {len(changed)} ({fixed} became right, {broken} were right before)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=ROOT / "model_store" / "default")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--split", default="dev")
    parser.add_argument("--maps", type=Path, default=None, help="default DATA/maps")
    parser.add_argument("--weights", choices=WEIGHTS_DTYPES, default="float16",
                        help="how a run's weights are stored before planning (float16; "
                             "int8 as the fine-map rows' folders keep them)")
    parser.add_argument("--learn-landmarks", metavar="SPLIT", default=None,
                        help="first give the model the landmark goals of DATA's SPLIT (its "
                             "training split), in a temporary folder")
    parser.add_argument("--landmark-goals", action=argparse.BooleanOptionalAction, default=True,
                        help="plan the served pass, with the folder's landmark goals (off: the "
                             "last pass and table are those of named goals alone)")
    args = parser.parse_args(argv)
    examples, maps = load_split(args.data, args.split, maps_dir=args.maps)
    graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
    runs = {}
    with tempfile.TemporaryDirectory() as scratch:
        folder = model_folder(args.model, Path(scratch), args.weights)
        if args.learn_landmarks:
            learned = LandmarkGoals.learn(*load_split(args.data, args.learn_landmarks,
                                                      maps_dir=args.maps))
            folder = repack_model(folder, Path(scratch) / "with-landmarks",
                                  landmark_goals=learned)
        for name, settings in PASSES.items():
            translator = Translator.load(folder, **settings)
            if name == "served" and (translator.stored.landmark_goals is None
                                     or not args.landmark_goals):
                break  # the folder has no landmark goals: served is "named goals"
            runs[name] = plans(translator, examples, maps)
    print(f"model {translator.name}@{translator.version}, {args.split} of {args.data} "
          f"({len(examples)} examples, maps {args.maps or args.data / 'maps'})")
    rows = {name: scored(res, examples, graphs) for name, (res, _) in runs.items()}
    for name, items in rows.items():
        s = score_corpus(items)
        print(f"{name:<12} EM {s.em:.2f}  F1 {s.f1:.2f}  ED {s.ed:.3f}  GM {s.gm:.2f}  "
              f"({runs[name][1]:.1f} s)")
    named = [named_goal(e.instruction, {n.id for n in maps[e.map_id].nodes}) for e in examples]
    missed = sum(g is not None and r.goal != g for g, r in zip(named, runs["own"][0],
                                                               strict=True))
    print(f"last sentence names a room on the map: {sum(g is not None for g in named)}; "
          f"the model's plan missed it: {missed}; named goals: "
          + changes(runs["own"][0], runs["named goals"][0], rows, ("own", "named goals")))
    last = list(runs)[-1]
    if last == "served":
        print("landmark goals: " + changes(runs["named goals"][0], runs["served"][0], rows,
                                           ("named goals", "served")))
    wrong = [(r.pred, r.gold) for r in rows[last] if r.pred != r.gold]
    by_cf = sum(only_cf_counts_differ(p, g) for p, g in wrong)
    print(f"wrong as served: {len(wrong)}; of them wrong only in their cf counts: {by_cf}")
    groups: dict[tuple[bool, bool], list[bool]] = {}
    for e, g, r in zip(examples, named, rows[last], strict=True):
        key = (g is not None, bool(landmark_words(e.instruction)))
        groups.setdefault(key, []).append(r.pred != r.gold)
    print("as served, by the last sentence: names a room / mentions a landmark: "
          "instructions, wrong")
    for (names, marks), wrongs in sorted(groups.items()):
        print(f"  {'yes' if names else 'no ':<3} / {'yes' if marks else 'no ':<3}  "
              f"{len(wrongs):5d}  {sum(wrongs):4d} ({100 * sum(wrongs) / len(wrongs):.1f}%)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
