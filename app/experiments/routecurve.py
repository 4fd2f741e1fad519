"""What driven routes buy on maps a model never saw: exact match against routes per map.

A new building is a map without the counts that separate its doors (how many
``cf`` steps a corridor takes). The routes driven on it give them
(``NavMap.routes``, read by an edge pointer's route memory). This module scores
finished held-out-maps runs on their held-out maps, each map given 0, 5, 10, ...
of its own plans as driven routes (:func:`app.data.driven.split_for_routes`;
the scored half is the same for every count), and writes the curve as Markdown.

With ``refine``, each map is instead refined from its driven routes
(:func:`app.refine.refine_map`) and planned on that fine-grained map by a model of
fine maps: the figure a user gets from driving N routes on a new building and
refining it. A refined map holds only the rooms its routes visit, so a scored example
whose start it lacks, or a map with no routes, counts as a miss (an empty plan).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from app.data.dataset import Example, load_split
from app.data.driven import split_for_routes
from app.maps.schema import NavMap
from app.refine import refine_map
from app.report import format_mean_std
from app.translator.evaluate import corpus_items, decode_items, evaluate_items
from app.translator.metrics import CorpusItem, CorpusScores, score_corpus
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
                counts: Sequence[int] = COUNTS, seed: int = 0, averaged: bool = False,
                refine: bool = False) -> dict[str, Any]:
    """Scores of every run at every count: ``{"runs": [...], "points": [...]}``; with
    ``averaged``, each run's averaged weights (:mod:`app.translator.training.averaging`). A model
    folder (an ensemble's too) may stand in for a run folder. With ``refine``, each map is
    planned as refined from its driven routes (the module's docstring)."""
    examples, maps = load_split(data_dir, split)
    points = []
    for run_dir in run_dirs:
        model, featurizer = _load(Path(run_dir), averaged)
        for n in counts:
            scored, driven = split_for_routes(examples, maps, per_map=n, seed=seed)
            point: dict[str, Any] = {}
            if refine:
                scores, point["plannable"] = _score_refined(model, featurizer, scored, driven)
            else:
                scores, _ = evaluate_items(model, featurizer.items(scored, driven))
            points.append({"run": str(run_dir), "routes_per_map": n,
                           "routes": sum(len(m.routes or ()) for m in driven.values()),
                           "scored": scores.n, "em": scores.em, "f1": scores.f1,
                           "ed": scores.ed, "gm": scores.gm,
                           "cf_counts_only": scores.cf_counts_only, **point})
    return {"data": str(data_dir), "split": split, "seed": seed,
            "maps": len({e.map_id for e in examples}), "runs": [str(d) for d in run_dirs],
            "weights": _weights(run_dirs, averaged), "refine": refine, "points": points}


def refined_maps(maps: dict[str, NavMap]) -> dict[str, NavMap]:
    """The fine-grained map of every map with driven routes, solved from them."""
    return {k: refine_map(m).map for k, m in maps.items() if m.routes}


def _score_refined(model: Any, featurizer: Any, scored: Sequence[Example],
                   driven: dict[str, NavMap]) -> tuple[CorpusScores, int]:
    """Scores of ``scored`` planned on the maps refined from ``driven``'s routes, and how
    many could be planned: the rest (their map has no routes, or its refined map lacks
    their start) count as empty plans. Gold plans stay in place notation."""
    fine = refined_maps(driven)
    starts = {k: {n.id for n in m.nodes} for k, m in fine.items()}
    plannable = [ex for ex in scored if ex.start in starts.get(ex.map_id, ())]
    items = featurizer.items(plannable, fine)
    rows = corpus_items(decode_items(model, items), items, gold_places=True)
    missed = [CorpusItem((), tuple(ex.behaviors), frozenset(), ex.goal, False)
              for ex in scored if ex.start not in starts.get(ex.map_id, ())]
    return score_corpus(rows + missed), len(plannable)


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


REFINED = ("- No training happens: each map is refined from its driven routes (`navplan maps "
           "refine`) and planned on that fine-grained map. A refined map holds only the rooms "
           "its routes visit: an example whose start it lacks, or any example of a map given no "
           "routes, counts as a miss (an empty plan), and the *plannable* column counts the "
           "rest. Gold plans stay in place notation.")
MEMORY = "- No training happens: the route memory reads the counts from the map at planning time."


def curve_markdown(doc: dict[str, Any], command: str) -> str:
    """The curve as a Markdown table, mean ± sample std over the runs."""
    counts = sorted({p["routes_per_map"] for p in doc["points"]})
    refine = bool(doc.get("refine"))
    lines = [
        "# Driven routes on unseen maps" + (", refined into fine-grained maps" if refine else ""),
        "",
        f"Written by `{command}` on {time.strftime('%Y-%m-%d')}.",
        "",
        f"- Runs (trained without these maps): {', '.join(f'`{r}`' for r in doc['runs'])}; "
        + WEIGHTS.get(str(doc.get("weights")), "each with its best epoch's weights."),
        f"- Data: split `{doc['split']}` of `{doc['data']}` ({doc['maps']} maps). Each map's "
        f"examples are shuffled (seed {doc['seed']}) and halved; the map gets up to N plans of "
        "the first half as driven routes (`NavMap.routes`), and the second half is scored, "
        "the same examples for every N.",
        REFINED if refine else MEMORY,
        "",
        "| routes per map | routes given | scored | " + ("plannable | " if refine else "")
        + "EM | F1 | ED | GM | wrong only in cf counts |",
        "|---|---|---|" + ("---|" if refine else "") + "---|---|---|---|---|",
    ]
    for n in counts:
        pts = [p for p in doc["points"] if p["routes_per_map"] == n]
        cells = [format_mean_std([float(p[k]) for p in pts], digits=3 if k == "ed" else 2)
                 for k in ("em", "f1", "ed", "gm", "cf_counts_only")]
        if refine:
            cells.insert(0, "/".join(sorted({str(p["plannable"]) for p in pts})))
        given = "/".join(sorted({str(p["routes"]) for p in pts}))
        lines.append(f"| {n} | {given} | {pts[0]['scored']} | " + " | ".join(cells) + " |")
    spread = (f"± is the sample std over the {len(doc['runs'])} runs." if len(doc["runs"]) > 1
              else "one run or model, so no ±.")
    lines += ["", f"EM, F1, GM and the last column in %, ED a mean count; {spread}", ""]
    return "\n".join(lines)
