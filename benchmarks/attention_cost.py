"""What the decoder's attention over the edges costs a decoding step, additive or dot.

    .venv/bin/python benchmarks/attention_cost.py
    .venv/bin/python benchmarks/attention_cost.py --rows 1,8 --calls 300 --rounds 3

Builds the edge pointer of ``--model`` (``model_store/default-fine``, additive attention
over the edges, as trained) and the same model with ``edge_attention="dot"``
(:class:`app.translator.models.attention.DotAttention`; every weight it shares with the
trained one copied, its query and key newly drawn with ``--seed``, so its plans are not
trained ones). Both are exported as the service exports them
(:func:`app.translator.compiled.compile_stages`). On the HTTP benchmark's map (the
dataset's fine map20, 314 edges) and the first ``--rows`` of its requests, it times the
compiled greedy run of ``RUN_STEPS`` steps (one ONNX Runtime session run, the unit a
plan's greedy search is made of) and the single step, taking turns between the two
models. A run's cost does not depend on what the weights say, only on the shapes, so
the figure holds for a dot model once trained; its accuracy is another matter, which
only training can tell.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import torch  # noqa: E402
from service_bench import workload  # noqa: E402

from app.data.dataset import DEFAULT_DATA_DIR  # noqa: E402
from app.maps.validate import load_map  # noqa: E402
from app.translator import api  # noqa: E402
from app.translator.compiled import CompiledStages, compile_stages  # noqa: E402
from app.translator.compiled_picks import RUN_STEPS  # noqa: E402
from app.translator.decoding.constraints import EdgeConstraint, RunConstraint  # noqa: E402
from app.translator.models.interface import build_model  # noqa: E402
from app.translator.store.files import resolve_model_dir  # noqa: E402


def dot_twin(model: torch.nn.Module, featurizer: object, seed: int) -> torch.nn.Module:
    """``model`` with dot-product attention over the edges: its other weights copied."""
    torch.manual_seed(seed)
    config = dataclasses.replace(model.config, edge_attention="dot")
    twin = build_model(config, featurizer)  # type: ignore[arg-type]
    missing, unexpected = twin.load_state_dict(model.state_dict(), strict=False)
    assert not missing and unexpected == ["graph_att.v.weight"], (missing, unexpected)
    return twin.eval()


def inputs(model: torch.nn.Module, stages: CompiledStages, batch: api.Batch
           ) -> tuple[dict[str, torch.Tensor], object, torch.Tensor, torch.Tensor]:
    """The decoding state, constraint, previous tokens and done flags of a first step."""
    with torch.no_grad():
        encoded = stages.edge_states(*model.edge_inputs(batch, model.keep_memory(batch)))
        words = stages.word_states(batch.words, batch.word_lengths)
        state = model.decoding_state(batch, words, encoded, None)
    start = RunConstraint.start if model.config.cf_runs else EdgeConstraint.start
    rows = batch.size
    return (state, start(batch.gt, batch.starts), torch.zeros(rows, dtype=torch.long),
            torch.zeros(rows, dtype=torch.bool))


def timed(fn: object, calls: int) -> float:
    """Median microseconds of ``fn()`` over ``calls`` calls."""
    seconds = []
    for _ in range(calls):
        began = time.perf_counter()
        fn()  # type: ignore[operator]
        seconds.append(time.perf_counter() - began)
    return 1e6 * statistics.median(seconds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=ROOT / "model_store" / "default-fine")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--rows", default="1,8", help="requests decoded at once")
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    translator = api.Translator.load(resolve_model_dir(args.model), named_goals=False,
                                     landmark_goals=False)
    additive = translator.edge_model
    assert additive is not None and additive.config.edge_attention == "additive"
    fz = translator.featurizer
    models = {"additive": additive.eval(), "dot": dot_twin(additive, fz, args.seed)}
    stages = {name: compile_stages(m, fz.batch(api.EXPORT_REQUESTS)) for name, m in models.items()}
    navmap = load_map(args.data / "maps-fine" / "map20.json")
    pairs = workload(args.data, 118)
    results: dict[tuple[str, int, str], list[float]] = {}
    for rows in (int(r) for r in args.rows.split(",")):
        batch = fz.batch([(navmap, s, t) for s, t in pairs[:rows]])
        feeds = {name: inputs(models[name], stages[name], batch) for name in models}
        for _ in range(args.rounds):  # taking turns
            for name, st in stages.items():
                state, constraint, prev, done = feeds[name]
                results.setdefault((name, rows, "run"), []).append(timed(
                    lambda st=st, s=state, c=constraint, p=prev, d=done:
                    st.greedy_pick(st.step, s, c, p, d), args.calls))
                results.setdefault((name, rows, "step"), []).append(timed(
                    lambda st=st, s=state, p=prev: st.step(s, p, None), args.calls))
    print(f"model {translator.name}@{translator.version}; fine map20 ({len(navmap.edges)} "
          f"edges); medians of {args.calls} calls, {args.rounds} rounds taking turns, 1 thread")
    print(f"{'rows':>4}  {'what':28s} {'additive, us':>24s} {'dot, us':>24s}  ratio")
    for rows in (int(r) for r in args.rows.split(",")):
        for what, label in (("run", f"greedy run of {RUN_STEPS} steps"), ("step", "one step")):
            a, d = results[("additive", rows, what)], results[("dot", rows, what)]
            print(f"{rows:4d}  {label:28s} {', '.join(f'{x:6.0f}' for x in a):>24s} "
                  f"{', '.join(f'{x:6.0f}' for x in d):>24s}  "
                  f"{statistics.median(d) / statistics.median(a):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
