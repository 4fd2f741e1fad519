"""How many rows a search should take at once: ``plan_batch`` throughput by rows a search.

    .venv/bin/python benchmarks/batch_rows.py
    .venv/bin/python benchmarks/batch_rows.py --model model_store/default --maps DATA/maps

Plans the HTTP benchmark's workload (map20 with the dataset's own instructions and
starts, ``service_bench.workload``), warm, as one ``plan_batch`` of ``--requests``
requests, the translator searching at most R requests at once (a beam of k takes R // k)
for each R of ``--rows``; ``auto`` is the translator's own choice
(:func:`app.translator.api.rows_at_once`). The settings take turns for ``--rounds``
rounds in one process, so that the machine's drift hits each; the report gives the
median plans/s and every round's.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import torch  # noqa: E402
from plan_stages import with_run_steps  # noqa: E402
from service_bench import workload  # noqa: E402

from app.data.dataset import DEFAULT_DATA_DIR  # noqa: E402
from app.maps.validate import load_map  # noqa: E402
from app.translator.api import PlanJob, Translator  # noqa: E402
from app.translator.compiled_picks import RUN_STEPS  # noqa: E402
from app.translator.store.files import resolve_model_dir  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=ROOT / "model_store" / "default-fine")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--maps", type=Path, help="default: DATA/maps-fine")
    parser.add_argument("--rows", default="auto,4,8,16,32,all",
                        help="requests a search takes at once (comma-separated; auto, all)")
    parser.add_argument("--requests", type=int, default=96)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--named-goals", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--run-steps", type=int, default=RUN_STEPS,
                        help="greedy steps a compiled run takes")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    translator = Translator.load(resolve_model_dir(args.model), compiled=True,
                                 named_goals=args.named_goals)
    with_run_steps(translator, args.run_steps)
    navmap = load_map((args.maps or args.data / "maps-fine") / "map20.json")
    jobs = [PlanJob(navmap, s, t) for s, t in (workload(args.data, 2000) * args.requests)
            [: args.requests]]
    translator.plan_batch(jobs)  # warm: every start's graph encoding cached
    own = translator._rows_at_once
    settings = args.rows.split(",")
    rates: dict[str, list[float]] = {r: [] for r in settings}
    for _ in range(args.rounds):
        for rows in settings:
            if rows == "auto":
                translator._rows_at_once = own  # type: ignore[method-assign]
            else:
                n = len(jobs) if rows == "all" else int(rows)
                translator._rows_at_once = (  # type: ignore[method-assign]
                    lambda requests, beam, n=n: max(1, n // beam))
            began = time.perf_counter()
            translator.plan_batch(jobs)
            rates[rows].append(len(jobs) / (time.perf_counter() - began))
    print(f"model {translator.name}@{translator.version}, greedy runs of {args.run_steps} "
          f"steps, named goals "
          f"{'on' if args.named_goals else 'off'}; plan_batch of {len(jobs)} requests on map20 "
          f"({len(navmap.edges)} edges), warm, {args.rounds} rounds taking turns; auto takes "
          f"{own(jobs, 1)} requests at once")
    for rows, values in rates.items():
        print(f"rows {rows:>4}: {statistics.median(values):7.1f} plans/s  "
              f"[{' '.join(f'{v:.0f}' for v in values)}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
