"""A Table-3-style markdown table: our runs per split, mean ± std over seeds, beside the paper.

>>> rows = [ResultRow("Ours with mask", "dev", [{"EM": 50.0, "F1": 90.0, "ED": 1.0, "GM": 51.0},
...                                              {"EM": 54.0, "F1": 92.0, "ED": 0.8, "GM": 55.0}],
...                   paper="ours_mask")]
>>> cells = results_markdown(rows).splitlines()[2].strip("| ").split(" | ")
>>> cells[:4], cells[6]
(['Ours with mask †', '2', '52.00 ± 2.83', '91.00 ± 1.41'], '57.31 / 91.91 / 0.91 / 57.31')
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from app.errors import InputError

__all__ = [
    "METRICS", "PAPER_TABLE3", "ResultRow", "TableError", "format_mean_std", "results_markdown",
]

METRICS = ("EM", "F1", "ED", "GM")

# The paper's Table 3, as listed in the dataset README: (test-repeated, test-new) EM/F1/ED/GM.
PAPER_TABLE3: dict[str, tuple[str, tuple[float, ...], tuple[float, ...]]] = {
    "baseline": ("Baseline (seq2seq + DFS path verification)",
                 (25.30, 79.83, 2.53, 26.28), (25.44, 81.38, 2.39, 25.44)),
    "ablation": ("Ablation (instruction only)",
                 (36.36, 90.28, 1.36, 36.36), (24.82, 88.65, 1.71, 24.92)),
    "ablation_mask": ("Ablation with mask",
                      (45.95, 90.08, 1.20, 46.05), (36.45, 88.31, 1.45, 36.56)),
    "ours_nomask": ("Ours without mask",
                    (52.47, 91.74, 0.95, 53.95), (21.94, 87.50, 1.78, 22.65)),
    "ours_mask": ("Ours with mask",
                  (57.31, 91.91, 0.91, 57.31), (38.52, 88.98, 1.32, 38.52)),
    "ours_nomask_ordered": ("Ours without mask, ordered triplets",
                            (57.21, 93.37, 0.79, 57.71), (33.36, 91.02, 1.37, 33.78)),
    "ours_mask_ordered": ("Ours with mask, ordered triplets",
                          (61.17, 93.54, 0.75, 61.36), (41.71, 90.22, 1.22, 41.81)),
}

RECONSTRUCTION_NOTE = (
    "† uses the map: run on the reconstructed, attribute-free maps of this dataset "
    "(each the union of the annotated routes on that map, so fewer distractors and no "
    "landmark attributes), where the paper used the original maps. Rows without † read "
    "no map and compare directly."
)
FINE_MAPS_NOTE = (
    "† uses the map: run on the fine-grained maps of this dataset (`maps-fine/`: corridor "
    "positions, door sides and junctions solved from the train and dev routes), where the "
    "paper used the original place-level maps. Rows without † read no map."
)


class TableError(InputError):
    """Result rows are inconsistent: unknown paper row, missing metric, no runs."""


@dataclass(frozen=True)
class ResultRow:
    model: str  # display name, one table row per distinct name
    split: str  # the evaluated split, one column group per distinct split ("dev", ...)
    runs: Sequence[Mapping[str, float]]  # one {"EM", "F1", "ED", "GM"} per seed
    paper: str | None = None  # key of PAPER_TABLE3 to print beside it
    uses_map: bool = True  # False for rows that never read the map (plain Ablation)


def format_mean_std(values: Sequence[float], *, digits: int = 2) -> str:
    """``"m"`` for one value, ``"m ± s"`` (sample std, n - 1) for several.

    >>> format_mean_std([61.0]), format_mean_std([1.0, 2.0, 3.0]), format_mean_std([0.5, 0.5])
    ('61.00', '2.00 ± 1.00', '0.50 ± 0.00')
    """
    if not values:
        raise TableError("no values to format")
    mean = sum(values) / len(values)
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _paper_cell(values: tuple[float, ...]) -> str:
    return " / ".join(f"{v:.2f}" for v in values)


def results_markdown(rows: Sequence[ResultRow], *, with_paper: bool = True,
                     fine: bool = False) -> str:
    """The markdown table, one row per model, ``EM F1 ED GM`` for each split, then the paper.

    EM, F1 and GM are percentages, ED a mean edit distance. "seeds" counts the runs
    behind a model's cells (the largest count over its splits).
    """
    if not rows:
        raise TableError("no result rows")
    models: dict[str, dict[str, ResultRow]] = {}
    splits: list[str] = []
    for row in rows:
        if not row.runs:
            raise TableError(f"{row.model!r} on {row.split!r} has no runs")
        for i, run in enumerate(row.runs):
            missing = [m for m in METRICS if m not in run]
            if missing:
                raise TableError(f"{row.model!r} on {row.split!r}, run {i}: "
                                 f"missing {', '.join(missing)}")
        if row.paper is not None and row.paper not in PAPER_TABLE3:
            raise TableError(f"unknown paper row {row.paper!r}; "
                             f"known: {', '.join(PAPER_TABLE3)}")
        per_split = models.setdefault(row.model, {})
        if row.split in per_split:
            raise TableError(f"{row.model!r} on {row.split!r} appears twice")
        per_split[row.split] = row
        if row.split not in splits:
            splits.append(row.split)
    header = ["model", "seeds"] + [f"{s} {m}" for s in splits for m in METRICS]
    if with_paper:
        header += ["paper test-repeated EM / F1 / ED / GM", "paper test-new EM / F1 / ED / GM"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for model, per_split in models.items():
        any_row = next(iter(per_split.values()))
        marked = any(r.uses_map for r in per_split.values())
        cells = [f"{model} †" if marked else model,
                 str(max(len(r.runs) for r in per_split.values()))]
        for split in splits:
            found = per_split.get(split)
            for m in METRICS:
                cells.append("–" if found is None
                             else format_mean_std([float(run[m]) for run in found.runs]))
        if with_paper:
            paper = next((r.paper for r in per_split.values() if r.paper), any_row.paper)
            if paper is None:
                cells += ["–", "–"]
            else:
                _, repeated, new = PAPER_TABLE3[paper]
                cells += [_paper_cell(repeated), _paper_cell(new)]
        lines.append("| " + " | ".join(cells) + " |")
    notes = [
        "",
        "EM, F1 and GM in %, ED as a mean count; mean ± sample std over the seeds listed.",
        FINE_MAPS_NOTE if fine else RECONSTRUCTION_NOTE,
    ]
    if with_paper:
        notes.append("The paper's figures are on its official test sets (test-repeated: new "
                     "routes on seen maps; test-new: unseen maps), not on these splits.")
    return "\n".join(lines + notes) + "\n"
