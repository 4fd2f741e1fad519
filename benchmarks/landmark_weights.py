"""How the landmark goals' weight and smoothing were chosen, and how far the choice carries.

    .venv/bin/python benchmarks/landmark_weights.py --model model_store/default-fine \
        --maps ../shared/data/behavioral-navigation/maps-fine

It learns the landmark goals of DATA's training split (app/translator/landmark_goals.py),
plans the split scored (dev) as the service does without them (named goals on), searches
each plan the goals are asked about again with their beam once, and then serves every
(weight, smoothing) of a grid through ``prefer_landmark_goals`` itself on those searches.
It prints the EM of each, split into two folds by map (alternate map ids of the split),
and the two-fold estimate: each fold's best setting scored on the other fold.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import DEFAULT_DATA_DIR, load_split  # noqa: E402
from app.translator.api import Translator  # noqa: E402
from app.translator.landmark_goals import (  # noqa: E402
    BEAM,
    LandmarkGoals,
    asked,
    prefer_landmark_goals,
)
from app.translator.plans import PlanJob, PlanResult  # noqa: E402

WEIGHTS = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
SMOOTHINGS = (0.1, 0.25, 0.5, 1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=ROOT / "model_store" / "default-fine")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--maps", type=Path, default=None, help="default DATA/maps")
    parser.add_argument("--split", default="dev")
    args = parser.parse_args()
    learned = LandmarkGoals.learn(*load_split(args.data, "train", maps_dir=args.maps))
    examples, maps = load_split(args.data, args.split, maps_dir=args.maps)
    translator = Translator.load(args.model, landmark_goals=False)
    jobs = [PlanJob(maps[e.map_id], e.start, e.instruction) for e in examples]
    served: list[PlanResult] = []
    for i in range(0, len(jobs), 64):
        served += translator.plan_batch(jobs[i: i + 64])
    again = [i for i, job in enumerate(jobs) if asked(job)]
    beams = dict(zip(again, translator.plan_batch([replace(jobs[i], beam_size=BEAM)
                                                   for i in again]), strict=True))
    by_job = {_key(jobs[i]): beams[i] for i in again}
    ids = sorted(maps)
    fold = [ids.index(e.map_id) % 2 for e in examples]
    plain = sum(r.behaviors == list(e.behaviors) for r, e in zip(served, examples, strict=True))
    print(f"{args.split}: {len(examples)} examples, {len(again)} asked about; the goals of "
          f"{len(learned.counts)} maps from train; without them EM "
          f"{100 * plain / len(examples):.2f}")
    grid: dict[tuple[float, float], list[int]] = {}
    for weight in WEIGHTS:
        for smoothing in SMOOTHINGS:
            goals = replace(learned, weight=weight, smoothing=smoothing)
            out = prefer_all(jobs, served, goals, translator, by_job)
            right = [0, 0]
            for r, e, f in zip(out, examples, fold, strict=True):
                right[f] += r.behaviors == list(e.behaviors)
            grid[(weight, smoothing)] = right
            print(f"  weight {weight:4.2f}  smoothing {smoothing:4.2f}  EM "
                  f"{100 * sum(right) / len(examples):.2f}  (folds {right[0]}, {right[1]})")
    total = 0
    for k in (0, 1):
        best = max(grid, key=lambda g: grid[g][k])
        total += grid[best][1 - k]
        print(f"fold {k} picks weight {best[0]}, smoothing {best[1]}: fold {1 - k} gets "
              f"{grid[best][1 - k]} of {fold.count(1 - k)}")
    print(f"two-fold estimate: EM {100 * total / len(examples):.2f}")


def _key(job: PlanJob) -> tuple[str, str, str]:
    return job.map.id, job.start, job.instruction


def prefer_all(jobs: list[PlanJob], served: list[PlanResult], goals: LandmarkGoals,
               translator: Translator, by_job: dict[tuple[str, str, str], PlanResult]
               ) -> list[PlanResult]:
    """``prefer_landmark_goals`` on ``served``, its searches answered from ``by_job``."""
    return prefer_landmark_goals(jobs, served, lambda wider: [by_job[_key(j)] for j in wider],
                                 goals, translator.featurizer.graph)


if __name__ == "__main__":
    main()
