"""Weight averaging: a run's final weights as the mean of its best and last epochs.

Early stopping ends a run ``patience`` epochs after its best one. The weights of
those two epochs lie on one trajectory, and their mean is often a better model
than either (the idea of stochastic weight averaging, with two points). The mean
is scored on the run's own dev split, the one early stopping already reads, and
kept only when its exact match is at least the best epoch's. The result is
written once beside the run (``averaged.pt``, ``averaged.json``) and reused.

>>> import torch
>>> mean_state({"w": torch.tensor([1.0, 3.0]), "n": torch.tensor([7])},
...            {"w": torch.tensor([3.0, 5.0]), "n": torch.tensor([9])})
{'w': tensor([2., 4.]), 'n': tensor([7])}
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from app.translator.evaluate import evaluate_items
from app.translator.item import Item
from app.translator.training.train import RunMismatch, RunResult, load_run

__all__ = ["AVERAGED", "RECORD", "average_run", "averaged_weights", "finish_run",
           "load_averaged_run", "mean_state", "tail_mean"]

AVERAGED = "averaged.pt"
RECORD = "averaged.json"


def mean_state(*states: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The mean of state dicts of one model; integer buffers (keys, counts) from the first."""
    first = states[0]
    for other in states[1:]:
        if other.keys() != first.keys():
            raise RunMismatch(f"the weight sets differ in "
                              f"{sorted(set(first) ^ set(other))[:5]}")
    return {k: (torch.stack([s[k].float() for s in states]).mean(0)).to(v.dtype)
            if v.is_floating_point() else v for k, v in first.items()}


def tail_mean(run_dir: Path, first: int, last: int) -> dict[str, torch.Tensor]:
    """The mean of a run's weights after each epoch from ``first`` to ``last`` (1-based,
    inclusive), as training keeps them (``epochs/N.pt``): stochastic weight averaging
    over the tail of one trajectory."""
    if not 1 <= first <= last:
        raise ValueError(f"epochs {first}..{last} are not a range of epochs")
    paths = [run_dir / "epochs" / f"{n}.pt" for n in range(first, last + 1)]
    missing = [p.name for p in paths if not p.exists()]
    if missing:
        raise RunMismatch(f"{run_dir} keeps no weights of epochs {', '.join(missing)}")
    return mean_state(*(torch.load(p, weights_only=True) for p in paths))


def finish_run(result: RunResult, dev_items: Sequence[Item], *, averaged: bool
               ) -> tuple[RunResult, dict[str, Any]]:
    """A trained run with the weights its row keeps (``averaged``: the mean of the best and
    last epochs where dev allows), and the averaging record ({} for the best epoch's)."""
    return average_run(result, dev_items) if averaged else (result, {})


def average_run(result: RunResult, dev_items: Sequence[Item]) -> tuple[RunResult, dict[str, Any]]:
    """``result`` with the averaged weights when they score at least as well on dev."""
    run_dir = result.run_dir
    record_path = run_dir / RECORD
    if record_path.exists():
        record: dict[str, Any] = json.loads(record_path.read_text("utf-8"))
    else:
        best = {k: v.detach().clone() for k, v in result.model.state_dict().items()}
        mean = mean_state(best, _last_epoch(run_dir))
        result.model.load_state_dict(mean)
        scores, _ = evaluate_items(result.model.eval(), dev_items,
                                   batch_size=result.train_config.eval_batch_size)
        result.model.load_state_dict(best)
        torch.save(mean, run_dir / AVERAGED)
        em = round(scores.em, 3)  # as the run's history rounds it
        record = {"best_epoch": result.best_epoch, "last_epoch": len(result.history),
                  "best_dev_em": result.best_dev_em, "averaged_dev_em": em,
                  "kept": em >= result.best_dev_em}
        record_path.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    return _kept(result, record), record


def load_averaged_run(run_dir: str | Path) -> RunResult:
    """A finished run as :func:`average_run` left it, read from its folder alone."""
    run_dir = Path(run_dir)
    result = load_run(run_dir)
    record_path = run_dir / RECORD
    if not record_path.exists():
        raise RunMismatch(f"{run_dir} has not been averaged yet ({RECORD}); run navplan "
                          "table3 for the averaged row first")
    return _kept(result, json.loads(record_path.read_text("utf-8")))


def _kept(result: RunResult, record: dict[str, Any]) -> RunResult:
    """``result`` with the weights ``record`` says were kept (the averaged or the best)."""
    if record["kept"]:
        result.model.load_state_dict(averaged_weights(result.run_dir))
    return replace(result, model=result.model.eval())


def averaged_weights(run_dir: Path) -> dict[str, torch.Tensor]:
    path = run_dir / AVERAGED
    if not path.exists():
        raise RunMismatch(f"{run_dir} has no averaged weights ({AVERAGED}); train its row")
    weights: dict[str, torch.Tensor] = torch.load(path, weights_only=True)
    return weights


def _last_epoch(run_dir: Path) -> dict[str, torch.Tensor]:
    path = run_dir / "checkpoint.pt"
    if not path.exists():
        raise RunMismatch(f"{run_dir} keeps no last-epoch checkpoint to average with")
    state: dict[str, torch.Tensor] = torch.load(path, weights_only=False)["model"]
    return state
