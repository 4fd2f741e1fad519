"""What driven routes buy on maps a model never saw: exact match against routes per map.

A new building is a map without the counts that separate its doors (how many
``cf`` steps a corridor takes). The routes driven on it give them
(``NavMap.routes``, read by an edge pointer's route memory). This module scores
finished held-out-maps runs on their held-out maps, each map given 0, 5, 10, ...
of its own plans as driven routes (:func:`app.data.driven.split_for_routes`;
the scored half is the same for every count), and writes the curve as Markdown.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from app.data.dataset import load_split
from app.data.driven import split_for_routes
from app.report import format_mean_std
from app.translator.evaluate import evaluate_items
from app.translator.store.files import is_model_folder
from app.translator.store.folder import load_model
from app.translator.training.averaging import load_averaged_run
from app.translator.training.train import load_run

__all__ = ["COUNTS", "route_curve", "curve_markdown"]

COUNTS = (0, 5, 10, 20, 40, 80)
WEIGHTS = {  # what the report says of the weights each kind of folder was scored with
    "averaged": "each with the mean of its best and last epochs' weights where that was kept "
                "(`app/translator/training/averaging.py`).",
    "best": "each with its best epoch's weights.",
    "stored": "each a model folder (an ensemble's members all trained without these maps), "
              "with its stored weights.",
    "mixed": "run folders with their best epoch's weights, and model folders with their "
             "stored ones.",
}


def route_curve(run_dirs: Sequence[Path], data_dir: Path, split: str, *,
                counts: Sequence[int] = COUNTS, seed: int = 0, averaged: bool = False
                ) -> dict[str, Any]:
    """Scores of every run at every count: ``{"runs": [...], "points": [...]}``; with
    ``averaged``, each run's averaged weights (:mod:`app.translator.training.averaging`). A model
    folder (an ensemble's too) may stand in for a run folder."""
    examples, maps = load_split(data_dir, split)
    points = []
    for run_dir in run_dirs:
        model, featurizer = _load(Path(run_dir), averaged)
        for n in counts:
            scored, driven = split_for_routes(examples, maps, per_map=n, seed=seed)
            scores, _ = evaluate_items(model, featurizer.items(scored, driven))
            points.append({"run": str(run_dir), "routes_per_map": n,
                           "routes": sum(len(m.routes or ()) for m in driven.values()),
                           "scored": scores.n, "em": scores.em, "f1": scores.f1,
                           "ed": scores.ed, "gm": scores.gm,
                           "cf_counts_only": scores.cf_counts_only})
    return {"data": str(data_dir), "split": split, "seed": seed,
            "maps": len({e.map_id for e in examples}), "runs": [str(d) for d in run_dirs],
            "weights": _weights(run_dirs, averaged), "points": points}


def _weights(run_dirs: Sequence[Path], averaged: bool) -> str:
    """Which weights the runs were scored with: averaged, best, stored, or mixed."""
    kinds = {"stored" if is_model_folder(d) else
             "averaged" if averaged else "best" for d in run_dirs}
    return kinds.pop() if len(kinds) == 1 else "mixed"


def _load(folder: Path, averaged: bool) -> tuple[Any, Any]:
    """A model folder (``model_store`` layout, an ensemble too) or a finished run folder."""
    if is_model_folder(folder):
        model, featurizer, _ = load_model(folder)
        return model, featurizer
    run = load_averaged_run(folder) if averaged else load_run(folder)
    return run.model, run.featurizer


def curve_markdown(doc: dict[str, Any], command: str) -> str:
    """The curve as a Markdown table, mean ± sample std over the runs."""
    counts = sorted({p["routes_per_map"] for p in doc["points"]})
    lines = [
        "# Driven routes on unseen maps",
        "",
        f"Written by `{command}` on {time.strftime('%Y-%m-%d')}.",
        "",
        f"- Runs (trained without these maps): {', '.join(f'`{r}`' for r in doc['runs'])}; "
        + WEIGHTS.get(str(doc.get("weights")), "each with its best epoch's weights."),
        f"- Data: split `{doc['split']}` of `{doc['data']}` ({doc['maps']} maps). Each map's "
        f"examples are shuffled (seed {doc['seed']}) and halved; the map gets up to N plans of "
        "the first half as driven routes (`NavMap.routes`), and the second half is scored, "
        "the same examples for every N.",
        "- No training happens: the route memory reads the counts from the map at planning "
        "time.",
        "",
        "| routes per map | routes given | scored | EM | F1 | ED | GM | wrong only in cf "
        "counts |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n in counts:
        pts = [p for p in doc["points"] if p["routes_per_map"] == n]
        cells = [format_mean_std([float(p[k]) for p in pts], digits=3 if k == "ed" else 2)
                 for k in ("em", "f1", "ed", "gm", "cf_counts_only")]
        given = "/".join(sorted({str(p["routes"]) for p in pts}))
        lines.append(f"| {n} | {given} | {pts[0]['scored']} | " + " | ".join(cells) + " |")
    spread = (f"± is the sample std over the {len(doc['runs'])} runs." if len(doc["runs"]) > 1
              else "one run or model, so no ±.")
    lines += ["", f"EM, F1, GM and the last column in %, ED a mean count; {spread}", ""]
    return "\n".join(lines)
