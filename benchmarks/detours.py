"""How many of the detour set's routes (tests/detours/detours.jsonl) a model follows exactly.

    .venv/bin/python benchmarks/detours.py                       # model_store/default
    .venv/bin/python benchmarks/detours.py --fine                # model_store/default-fine
    .venv/bin/python benchmarks/detours.py --as-served           # both, as the service pairs them
    .venv/bin/python benchmarks/detours.py --fine --no-named-goals   # the model's own plans
    .venv/bin/python benchmarks/detours.py --fine --set tests/landmarks/landmarks.jsonl \
        --no-landmark-goals                                      # the landmark sets, without

With ``--fine`` the items with a ``fine_plan`` are planned on the maps' fine-grained twins
(maps/<id>-fine.json) and judged against that plan. With ``--as-served`` the place-level
maps are planned as the service plans them: the model beside model_store/default-fine's,
which plans a map drawn to scale on its layout twin (app/translator/pair.py).

Each item is planned from its start on its bundled map (maps/<id>.json). An item is
followed exactly when the predicted behaviors equal the gold ones and, on a place-level
map, where behaviors alone may fit several node paths, the node path is the gold one too.
The report also counts the plans that are right once every ``cf`` step is left out (the
turns, exits and entries of the detour, whatever the corridor counts) and the plans that
reach the gold goal, then lists every failure with its gold and predicted plans.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import format_answer, parse_answer  # noqa: E402
from app.graph.behavioral import BehavioralGraph, Step  # noqa: E402
from app.maps import NavMap, load_map  # noqa: E402
from app.service.inference import load_translator  # noqa: E402
from app.translator.plans import PlanJob  # noqa: E402

DEFAULT_SET = ROOT / "tests" / "detours" / "detours.jsonl"
DEFAULT_MODEL = ROOT / "model_store" / "default"
DEFAULT_FINE_MODEL = ROOT / "model_store" / "default-fine"
PLAN_KEY = {False: "plan", True: "fine_plan"}  # the gold plan's field, by the map's kind


@dataclass
class Outcome:
    map_id: str
    instruction: str
    gold: str
    predicted: str
    exact: bool
    turns_right: bool
    goal_right: bool


def load_set(path: Path) -> list[dict[str, str]]:
    items = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if line.strip():
            try:
                items.append(json.loads(line))
            except json.JSONDecodeError as err:
                raise SystemExit(f"{path}:{n}: not JSON: {err}") from err
    return items


def _without_cf(behaviors: list[str]) -> list[str]:
    return [b for b in behaviors if b != "cf"]


def judge(item: dict[str, str], graph: BehavioralGraph, behaviors: list[str],
          path: list[str]) -> Outcome:
    start, steps = parse_answer(item[PLAN_KEY[graph.fine]])
    gold = [s.behavior for s in steps]
    gold_path = graph.execute(start, steps)
    exact = behaviors == gold and (graph.fine or path == gold_path)
    shown = format_answer(start, [Step(b, graph.place(t))
                                  for b, t in zip(behaviors, path[1:], strict=False)])
    return Outcome(item["map"], item["instruction"], item[PLAN_KEY[graph.fine]], shown, exact,
                   _without_cf(behaviors) == _without_cf(gold),
                   bool(path) and graph.place(path[-1]) == graph.place(gold_path[-1]))


def run(model: Path, items: list[dict[str, str]], maps_dir: Path, batch: int = 16, *,
        fine: bool = False, fine_model: Path | None = None, named_goals: bool = True,
        landmark_goals: bool = True) -> list[Outcome]:
    translator = load_translator(model, "torch", fine_model, layout_twins=True,
                                 named_goals=named_goals,  # as the service loads them; both
                                 landmark_goals=named_goals and landmark_goals)  # off: own
    maps: dict[str, NavMap] = {}
    graphs: dict[str, BehavioralGraph] = {}
    suffix = "-fine" if fine else ""
    for item in items:
        if item["map"] not in maps:
            maps[item["map"]] = load_map(maps_dir / f"{item['map']}{suffix}.json")
            graphs[item["map"]] = BehavioralGraph(maps[item["map"]])
    outcomes = []
    for i in range(0, len(items), batch):
        chunk = items[i: i + batch]
        results = translator.plan_batch([PlanJob(maps[it["map"]], it["start"], it["instruction"])
                                         for it in chunk])
        outcomes += [judge(it, graphs[it["map"]], list(r.behaviors), list(r.path))
                     for it, r in zip(chunk, results, strict=True)]
    return outcomes


def report(model: Path | str, outcomes: list[Outcome], seconds: float) -> str:
    n = len(outcomes)
    exact = sum(o.exact for o in outcomes)
    turns = sum(o.turns_right for o in outcomes)
    goals = sum(o.goal_right for o in outcomes)
    pct = 100.0 * exact / n if n else 0.0
    lines = [f"model: {model}",
             f"followed exactly: {exact} of {n} ({pct:.1f}%)",
             f"right once every cf step is left out: {turns} of {n}",
             f"reached the gold goal: {goals} of {n}"]
    for map_id in sorted({o.map_id for o in outcomes}):
        mine = [o for o in outcomes if o.map_id == map_id]
        lines.append(f"  {map_id}: {sum(o.exact for o in mine)} of {len(mine)} exactly")
    lines.append(f"planned in {seconds:.1f} s")
    failures = [o for o in outcomes if not o.exact]
    if failures:
        lines.append(f"\n{len(failures)} failure(s):")
    for o in failures:
        lines += [f"- [{o.map_id}] {o.instruction}", f"    gold:      {o.gold}",
                  f"    predicted: {o.predicted}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=None,
                        help="model folder or pointer file (default: model_store/default, "
                             "with --fine model_store/default-fine)")
    parser.add_argument("--set", type=Path, default=DEFAULT_SET, dest="set_path",
                        help="detour set, one JSON object a line")
    parser.add_argument("--maps", type=Path, default=ROOT / "maps",
                        help="folder of the maps the set names")
    parser.add_argument("--fine", action="store_true",
                        help="plan the items that have a fine_plan on the fine-grained twins")
    parser.add_argument("--as-served", action="store_true",
                        help="pair the model with model_store/default-fine's, as the service "
                             "does: maps drawn to scale are planned on their layout twins")
    parser.add_argument("--named-goals", action=argparse.BooleanOptionalAction, default=True,
                        help="end plans in the room the last sentence names, as the service "
                             "does by default (app/translator/goals.py); off, landmark goals "
                             "are off too: the model's own plans")
    parser.add_argument("--landmark-goals", action=argparse.BooleanOptionalAction,
                        default=True, help="end plans by the landmarks the last sentence "
                        "mentions, as the service does by default "
                        "(app/translator/landmark_goals.py)")
    args = parser.parse_args(argv)
    items = load_set(args.set_path)
    if args.fine:
        items = [it for it in items if PLAN_KEY[True] in it]
    model = args.model or (DEFAULT_FINE_MODEL if args.fine else DEFAULT_MODEL)
    if args.as_served and args.fine:
        raise SystemExit("detours: --as-served plans the place-level maps; leave out --fine")
    fine_model = DEFAULT_FINE_MODEL if args.as_served else None
    began = time.perf_counter()
    outcomes = run(model, items, args.maps, fine=args.fine, fine_model=fine_model,
                   named_goals=args.named_goals, landmark_goals=args.landmark_goals)
    shown = f"{model} with {fine_model} for maps drawn to scale" if fine_model else str(model)
    shown += "" if args.named_goals else " (--no-named-goals)"
    shown += "" if args.landmark_goals or not args.named_goals else " (--no-landmark-goals)"
    print(report(shown, outcomes, time.perf_counter() - began))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
