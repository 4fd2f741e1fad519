"""Where a lone plan's time goes: each stage of ``Translator.plan``, timed on the real path.

    .venv/bin/python benchmarks/plan_stages.py
    .venv/bin/python benchmarks/plan_stages.py --no-named-goals --engine torch
    .venv/bin/python benchmarks/plan_stages.py --beam 4 --beam-steps 1

Plans the HTTP benchmark's workload (map20's fine map with the dataset's own
instructions and starts, ``service_bench.workload``) one at a time, warm, with
``model_store/default-fine``. Each stage's function is wrapped with a timer for
the run, so the figures are those of the code the service runs; stages nest
(the search holds the steps, the decode holds the search), and named goals hold
the searches they start again. The report gives each stage's mean milliseconds a
plan, the decoding steps, and what one step costs inside the model and around it.
``--beam`` plans every request with that beam; ``--run-steps`` and ``--beam-steps``
export the compiled engine's greedy and beam runs with that many steps.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import torch  # noqa: E402
from service_bench import workload  # noqa: E402

from app.data.dataset import DEFAULT_DATA_DIR  # noqa: E402
from app.maps.validate import load_map  # noqa: E402
from app.translator import api, compiled, compiled_picks, featurizer  # noqa: E402
from app.translator.decoding import search  # noqa: E402
from app.translator.models import edge_pointer  # noqa: E402
from app.translator.store.files import resolve_model_dir  # noqa: E402

# (owner, attribute, label), outermost first
STAGES: list[tuple[Any, str, str]] = [
    (api.Translator, "_searched", "featurize, decode, results"),
    (featurizer.Featurizer, "batch", "  featurize"),
    (api.Translator, "_decode", "  decode (cache, encoders, search)"),
    (compiled.CompiledStages, "word_states", "    instruction encoder"),
    (edge_pointer, "search_edges", "    search and its plans"),
    (search.GreedySearch, "search", "      greedy search"),
    (search.BeamSearch, "search", "      beam search"),
    (compiled.CompiledStages, "step", "        model steps"),
    (api, "honour_named_goals", "named goals (with their searches)"),
]


# the compiled engine's whole search steps (app.translator.compiled_picks), on its stages
COMPILED = [("greedy_pick", "        compiled greedy runs"),
            ("beam_pick", "        compiled beam runs")]


def timed(owner: Any, name: str, label: str, spent: Counter[str], calls: Counter[str]
          ) -> Callable[[], None]:
    """Wrap ``owner.name`` to add its time to ``spent[label]``; returns the undo."""
    original = getattr(owner, name)

    @functools.wraps(original)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        began = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent[label] += time.perf_counter() - began
            calls[label] += 1

    setattr(owner, name, wrapper)
    return lambda: setattr(owner, name, original)


def with_run_steps(translator: api.Translator, steps: int,
                   beam_steps: int = compiled_picks.BEAM_RUN_STEPS) -> None:
    """Export ``translator``'s stages again with greedy runs of ``steps`` steps and beam
    runs of ``beam_steps``, unless that is what they have."""
    if (steps, beam_steps) != (compiled_picks.RUN_STEPS, compiled_picks.BEAM_RUN_STEPS):
        assert translator.edge_model is not None
        translator.stages = compiled.compile_stages(
            translator.edge_model, translator.featurizer.batch(api.EXPORT_REQUESTS),
            run_steps=steps, beam_steps=beam_steps)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=ROOT / "model_store" / "default-fine")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--engine", choices=("onnx", "torch"), default="onnx")
    parser.add_argument("--named-goals", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--rounds", type=int, default=2, help="passes over the workload")
    parser.add_argument("--run-steps", type=int, default=compiled_picks.RUN_STEPS,
                        help="greedy steps a compiled run takes")
    parser.add_argument("--beam-steps", type=int, default=compiled_picks.BEAM_RUN_STEPS,
                        help="beam steps a compiled run takes")
    parser.add_argument("--beam", type=int, default=1, help="the beam every plan asks for")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    translator = api.Translator.load(resolve_model_dir(args.model),
                                     compiled=args.engine == "onnx",
                                     named_goals=args.named_goals)
    if args.engine == "onnx":
        with_run_steps(translator, args.run_steps, args.beam_steps)
    navmap = load_map(args.data / "maps-fine" / "map20.json")
    pairs = workload(args.data, 118)
    for start, text in pairs:  # warm: every start's graph encoding cached
        translator.plan(navmap, start, text)
    spent: Counter[str] = Counter()
    calls: Counter[str] = Counter()
    stages = [*STAGES, *((translator.stages, name, label) for name, label in COMPILED
                         if hasattr(translator.stages, name))]  # the compiled engine's own
    undo = [timed(o, n, label, spent, calls) for o, n, label in stages]
    latencies, steps = [], []
    try:
        for _ in range(args.rounds):
            for start, text in pairs:
                began = time.perf_counter()
                result = translator.plan(navmap, start, text, beam_size=args.beam)
                latencies.append(time.perf_counter() - began)
                steps.append(result.decode_steps)
    finally:
        for u in undo:
            u()
    n = len(latencies)
    print(f"model {translator.name}@{translator.version}, engine {translator.engine}, named "
          f"goals {'on' if args.named_goals else 'off'}, beam {args.beam}; {n} plans on map20 "
          "(fine, 314 triplets), warm, one at a time")
    print(f"plan: mean {1e3 * sum(latencies) / n:.2f} ms, p50 "
          f"{1e3 * statistics.median(latencies):.2f} ms; decoding steps a plan: mean "
          f"{sum(steps) / n:.1f}, median {statistics.median(steps):g}")
    for _, _, label in stages:
        if calls[label]:
            print(f"{label:40s} {1e3 * spent[label] / n:6.2f} ms a plan ({calls[label]} calls)")
    runs = (getattr(translator.stages, "greedy_pick", None),
            getattr(translator.stages, "beam_pick", None))
    for outer, (_, inner), run in zip(("      greedy search", "      beam search"),
                                      COMPILED, runs, strict=True):
        if calls[inner]:  # compiled: a run of steps is one session run (mask, step, pick, follow)
            what = f"a run of {run.steps} steps"
            print(f"{outer.strip()}, {what}: {1e6 * spent[inner] / calls[inner]:.0f} us in one "
                  f"ONNX run, {1e6 * (spent[outer] - spent[inner]) / calls[inner]:.0f} us "
                  "around it (history)")
    model = "        model steps"
    if calls[model]:  # eager torch
        searches = spent["      greedy search"] + spent["      beam search"]
        print(f"one step (greedy and beam alike): {1e6 * spent[model] / calls[model]:.0f} us "
              f"in the model, {1e6 * (searches - spent[model]) / calls[model]:.0f} us of "
              "search around it (mask, pick, follow, history)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
