"""Tail averaging: a training run's dev EM with its weights averaged over its last epochs.

    .venv/bin/python benchmarks/tail_average.py \
        runs/fine/table3/edge-pointer-fine-chained/s1/full \
        --maps ../shared/data/behavioral-navigation/maps-fine \
        --save /tmp/tail-model          # the best window as a model folder

Training keeps the weights after every epoch (``epochs/N.pt``). For each first epoch F
of those, the mean of epochs F..last (``tail_mean``) is scored on the dev split, greedy,
as Table 3 scores a run, beside the best epoch alone and the mean of the best and the
last epochs (the averaged rows' rule, ``averaging.py``). Dev picks the window here just
as it picks the best epoch, so a window's figure is a little optimistic; score the saved
folder on other maps (``benchmarks/named_goals.py --model``) before trusting it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from app.data.dataset import DEFAULT_DATA_DIR, load_split  # noqa: E402
from app.translator.evaluate import evaluate_items  # noqa: E402
from app.translator.store.folder import save_model  # noqa: E402
from app.translator.training.averaging import mean_state, tail_mean  # noqa: E402
from app.translator.training.train import load_run  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a training run's folder (one still training: "
                        "its epochs so far)")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--maps", type=Path, default=None, help="default DATA/maps")
    parser.add_argument("--split", default="dev")
    parser.add_argument("--first", type=int, action="append", default=None,
                        help="score only the windows that start at these epochs")
    parser.add_argument("--save", type=Path, default=None,
                        help="write the best window's weights as a model folder here")
    args = parser.parse_args(argv)
    run = load_run(args.run, unfinished=True)
    examples, maps = load_split(args.data, args.split, maps_dir=args.maps)
    items = run.featurizer.items(examples, maps)
    kept = sorted(int(p.stem) for p in (args.run / "epochs").glob("*.pt"))
    if not kept:
        print(f"{args.run} keeps no epoch weights (epochs/N.pt)", file=sys.stderr)
        return 1
    last = len(run.history)
    best = {k: v.detach().clone() for k, v in run.model.state_dict().items()}
    model = run.model

    def score(label: str, weights: dict[str, torch.Tensor]) -> float:
        model.load_state_dict(weights)
        t0 = time.perf_counter()
        scores, _ = evaluate_items(model.eval(), items,
                                   batch_size=run.train_config.eval_batch_size)
        print(f"{label:<28} EM {scores.em:6.2f}  F1 {scores.f1:6.2f}  GM {scores.gm:6.2f}  "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
        return scores.em

    print(f"{args.run}: {last} epochs, best {run.best_epoch} (dev EM {run.best_dev_em:.2f} in "
          f"training), weights kept of epochs {kept[0]}..{kept[-1]}; {args.split}, "
          f"{len(items)} examples")
    score(f"best epoch ({run.best_epoch})", best)
    if last in kept:
        score(f"mean of best and last ({last})",
              mean_state(best, tail_mean(args.run, last, last)))
    windows = {first: tail_mean(args.run, first, last) for first in kept
               if first < last and all(n in kept for n in range(first, last + 1))
               and (args.first is None or first in args.first)}
    ems = {first: score(f"mean of epochs {first}..{last}", w) for first, w in windows.items()}
    if args.save is not None and ems:
        first = max(ems, key=lambda f: (ems[f], f))
        model.load_state_dict(windows[first])
        tc = run.train_config
        card = "\n".join([
            f"# {args.save.name}", "",
            f"The mean of the weights after epochs {first}..{last} of the training run "
            f"`{args.run}` (seed {tc.seed}; its best epoch alone: {run.best_epoch}), written "
            "by `benchmarks/tail_average.py`, which chose the window by dev exact match.", "",
            f"- Data: behavioral-navigation, split `train` ({tc.chained} chained examples "
            "added); the window and the run's early stopping read dev.",
            f"- Figures (greedy, no named goals): dev EM {ems[first]:.2f}.", ""])
        save_model(args.save, model, run.featurizer, run.model_config, tc,
                   name=args.save.name, card=card,
                   metrics={"dev": {"EM": ems[first]}, "tail": [first, last],
                            "source": str(args.run)})
        print(f"saved the mean of epochs {first}..{last} to {args.save}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
