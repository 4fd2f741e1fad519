"""Figures for the reproduction report: decoder attention (like the paper's Fig. 2), accuracy.

Figures are drawn on a bare Agg canvas, so nothing here touches matplotlib's global
backend or pyplot state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from app.errors import InputError

__all__ = ["ReportError", "attention_heatmap", "position_accuracy_plot", "top_columns"]


class ReportError(InputError):
    """Report inputs are inconsistent (shapes, empty series) or a file cannot be written."""


def top_columns(weights: Sequence[Sequence[float]], k: int) -> list[int]:
    """The ``k`` columns with the highest attention at any step, in order of their peak step.

    >>> top_columns([[0.1, 0.8, 0.1], [0.7, 0.2, 0.1]], 2)
    [1, 0]
    """
    n_cols = len(weights[0])
    peak = [max(row[j] for row in weights) for j in range(n_cols)]
    chosen = sorted(range(n_cols), key=lambda j: (-peak[j], j))[:k]
    first_peak = {j: max(range(len(weights)), key=lambda t: (weights[t][j], -t)) for j in chosen}
    return sorted(chosen, key=lambda j: (first_peak[j], -peak[j], j))


def _save(fig: Figure, out_png: Path) -> Path:
    out_png = Path(out_png)
    try:
        out_png.parent.mkdir(parents=True, exist_ok=True)
        FigureCanvasAgg(fig)
        fig.savefig(out_png, format="png", dpi=150, bbox_inches="tight")
    except OSError as err:
        raise ReportError(f"cannot write {out_png}: {err}") from err
    return out_png


def attention_heatmap(triplets: Sequence[str], behaviors: Sequence[str],
                      weights: Sequence[Sequence[float]], out_png: Path, *, title: str,
                      top_k: int = 12, annotate: bool = True) -> Path:
    """Decoder attention over triplets: one row per decoding step, the top ``top_k`` columns.

    ``weights[t][j]`` is the attention of step ``t`` (which decoded ``behaviors[t]``)
    on ``triplets[j]``. Columns are the triplets that any step attends to most,
    ordered by the step where they peak, so a plan that follows the map reads as a
    diagonal. Returns ``out_png``.
    """
    if not behaviors:
        raise ReportError("attention heatmap needs at least one decoding step")
    if len(weights) != len(behaviors):
        raise ReportError(f"attention has {len(weights)} rows but {len(behaviors)} behaviors")
    if not triplets:
        raise ReportError("attention heatmap needs at least one triplet")
    for t, row in enumerate(weights):
        if len(row) != len(triplets):
            raise ReportError(f"attention row {t} has {len(row)} weights for "
                              f"{len(triplets)} triplets")
    if top_k < 1:
        raise ReportError(f"top_k must be at least 1, got {top_k}")
    cols = top_columns(weights, top_k)
    grid = [[float(row[j]) for j in cols] for row in weights]  # (T, K)
    n_rows, n_cols = len(grid), len(cols)
    fig = Figure(figsize=(max(4.0, 0.75 * n_cols + 2.5), max(2.5, 0.45 * n_rows + 2.0)))
    ax = fig.add_subplot()
    image = ax.imshow(grid, cmap="viridis", vmin=0.0, vmax=max(1e-9, max(map(max, grid))),
                      aspect="auto")
    ax.set_xticks(range(n_cols), [triplets[j] for j in cols], rotation=55, ha="right",
                  rotation_mode="anchor", fontsize=9)
    ax.set_yticks(range(n_rows), [f"{t + 1}. {b}" for t, b in enumerate(behaviors)], fontsize=9)
    ax.set_xlabel("graph triplets (most attended)", fontsize=10)
    ax.set_ylabel("decoding step: behavior", fontsize=10)
    ax.set_title(title, fontsize=11)
    if annotate and n_rows * n_cols <= 400:
        top = max(map(max, grid))
        for t in range(n_rows):
            for k in range(n_cols):
                v = grid[t][k]
                if v >= 0.05:
                    ax.text(k, t, f"{v:.2f}", ha="center", va="center", fontsize=7,
                            color="black" if v > 0.6 * top else "white")
    fig.colorbar(image, ax=ax, fraction=0.04, pad=0.02).ax.tick_params(labelsize=8)
    return _save(fig, out_png)


def position_accuracy_plot(series: Mapping[str, Sequence[Mapping[str, Any]]], out_png: Path,
                           *, title: str = "Accuracy by position in the plan",
                           min_count: int = 20) -> Path:
    """Behavior accuracy at each plan position, one line per model.

    ``series`` maps a model name to its ``CorpusScores.by_position`` rows
    (``{"position", "n", "accuracy"}``); positions with fewer than ``min_count``
    gold plans are left out, as their accuracy is noise.
    """
    if not series:
        raise ReportError("position accuracy plot needs at least one series")
    fig = Figure(figsize=(7.0, 4.0))
    ax = fig.add_subplot()
    drawn = 0
    for name, rows in series.items():
        try:
            pts = sorted((int(r["position"]) + 1, float(r["accuracy"])) for r in rows
                         if int(r["n"]) >= min_count)
        except (KeyError, TypeError, ValueError) as err:
            raise ReportError(f"series {name!r}: rows need position, n and accuracy ({err})"
                              ) from None
        if pts:
            ax.plot([p for p, _ in pts], [a for _, a in pts], marker="o", markersize=3,
                    label=name)
            drawn += 1
    if not drawn:
        raise ReportError(f"no series has a position with at least {min_count} plans")
    ax.set_xlabel("position in the gold plan (1 = first behavior)", fontsize=10)
    ax.set_ylabel("behavior accuracy (%)", fontsize=10)
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.set_title(title, fontsize=11)
    ax.legend(fontsize=8)
    return _save(fig, out_png)
