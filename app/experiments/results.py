"""``docs/results.md`` from the cached Table 3 runs: table, run times, figures, errors."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from app.data.dataset import Example
from app.experiments.baselines import baseline_table
from app.experiments.heading import report_header
from app.experiments.plan import Table3
from app.experiments.rows import RETIRED, ROWS
from app.maps.schema import NavMap
from app.report import (
    PAPER_TABLE3,
    ReportError,
    ResultRow,
    attention_heatmap,
    format_mean_std,
    position_accuracy_plot,
    results_markdown,
)
from app.translator.store.files import is_model_folder

__all__ = ["write_results"]

Data = tuple[list[Example], dict[str, NavMap]]
SPLITS = (("full", "dev", "dev"), ("heldout", "dev", "seen maps"),
          ("heldout", "heldout", "unseen maps"))
FINDINGS = "## Findings"  # the heading of the hand-written part of the report, kept as is
HEATMAP_ROWS = ("ours-mask-ordered", "ours-mask", "ours-nomask-ordered", "ours-nomask",
                "edge-pointer")


def _paper_key(row: str) -> str | None:
    """The paper's name of a row; None for rows of navplan's own."""
    key = row.replace("-", "_")
    return key if key in PAPER_TABLE3 else None


def _uses_map(row: str) -> bool:
    return RETIRED[row].uses_map if row in RETIRED else ROWS[row].uses_map


def _label(row: str) -> str:
    """A row's name in the report's tables: a retired row's marked historical."""
    return f"{row} (historical)" if row in RETIRED else row


def _title(row: str) -> str:
    return f"{RETIRED[row].title} (historical)" if row in RETIRED else ROWS[row].title


def _historical(docs: Sequence[dict[str, Any]], rows: Sequence[str], *, findings: bool
                ) -> list[str]:
    """A note on the retired rows whose records the report shows; ``findings``: the report
    keeps hand-written findings, which tell what was tried."""
    shown = [r for r in rows if r in RETIRED and any(d["row"] == r for d in docs)]
    if not shown:
        return []
    names = " and ".join(f"`{r}`" for r in shown)
    one = len(shown) == 1
    see = " (see *Tried, and not kept* under Findings)" if findings else ""
    return [f"*Historical*: {names} {'was' if one else 'were'} tried and not kept{see}; the "
            f"{'row is' if one else 'rows are'} gone from the code, and "
            f"{'its' if one else 'their'} records are kept here as a history.", ""]


def _headlines(docs: Sequence[dict[str, Any]], row: str, kind: str, split: str
               ) -> list[dict[str, float]]:
    """EM/F1/ED/GM of every seed's run of ``row`` (``kind``) on ``split``."""
    return [d["splits"][split]["headline"] for d in docs
            if d["row"] == row and d["kind"] == kind and split in d["splits"]]


def _table(docs: Sequence[dict[str, Any]], rows: Sequence[str], *, fine: bool) -> str:
    out: list[ResultRow] = []
    for row in rows:
        for kind, split, label in SPLITS:
            runs = _headlines(docs, row, kind, split)
            if runs:
                out.append(ResultRow(_title(row), label, runs,
                                     paper=_paper_key(row), uses_map=_uses_map(row)))
    return results_markdown(out, fine=fine) if out else "_No finished runs yet._\n"


def _summary(docs: Sequence[dict[str, Any]], rows: Sequence[str]) -> list[str]:
    """One line per row: EM / F1 / ED / GM on dev, seen and unseen maps (mean over seeds)."""
    lines = ["| row | dev EM / F1 / ED / GM | seen maps EM / F1 / ED / GM "
             "| unseen maps EM / F1 / ED / GM |", "|---|---|---|---|"]
    for row in rows:
        cells = []
        for kind, split, _ in SPLITS:
            runs = _headlines(docs, row, kind, split)
            cells.append(" / ".join(format_mean_std([float(r[m]) for r in runs])
                                    for m in ("EM", "F1", "ED", "GM")) if runs else "–")
        if any(c != "–" for c in cells):
            lines.append(f"| `{row}`{_label(row)[len(row):]} | " + " | ".join(cells) + " |")
    return lines


def _cpu_min(history: Sequence[dict[str, Any]]) -> float:
    return sum(h.get("cpu_seconds", 0.0) for h in history) / 60


def _cpu_minutes(plan: Table3, d: dict[str, Any]) -> str:
    done = plan.run_dir(d["row"], d["seed"], d["kind"]) / "done.json"
    if not done.exists():
        return "–"
    return f"{_cpu_min(json.loads(done.read_text('utf-8'))['history']):.1f}"


def _times(plan: Table3, docs: Sequence[dict[str, Any]], rows: Sequence[str]) -> list[str]:
    lines = ["| row | run | seed | epochs | best epoch | wall time (min) | CPU time (min) "
             "| wall s / epoch |", "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        for d in sorted((d for d in docs if d["row"] == row), key=lambda d: (d["kind"], d["seed"])):
            per = d["epoch_seconds"]
            wall = d.get("wall_seconds")
            lines.append(f"| {_label(row)} | {d['kind']} | {d['seed']} | "
                         f"{d.get('epochs') or '–'} | "
                         f"{d.get('best_epoch') or '–'} | "
                         f"{'–' if wall is None else f'{wall / 60:.1f}'} | "
                         f"{_cpu_minutes(plan, d)} | "
                         f"{f'{sum(per) / len(per):.0f}' if per else '–'} |")
    return lines


def _rebuilt(docs: Sequence[dict[str, Any]]) -> list[str]:
    """A note on run records rebuilt from a committed final model (no epoch history)."""
    rebuilt = sorted(d["row"] for d in docs if d.get("source"))
    if not rebuilt:
        return []
    return [f"Records rebuilt from the committed final model, scored afresh: "
            f"{', '.join(rebuilt)}. Their wall time and best epoch are those the model's "
            "`metrics.json` recorded; the epoch count and CPU time were not kept.", ""]


def _in_progress(plan: Table3) -> list[str]:
    """Runs with a checkpoint but no evaluation yet (an unfinished sitting)."""
    import torch

    lines = []
    for ckpt in sorted((plan.runs_dir / "table3").glob("*/s*/*/checkpoint.pt")):
        if (ckpt.parent / "eval.json").exists():
            continue
        state = torch.load(ckpt, weights_only=False, map_location="cpu")["state"]
        row, seed, kind = ckpt.parts[-4], ckpt.parts[-3], ckpt.parts[-2]
        lines.append(f"- {row} {seed} {kind}: {state['epoch']} epochs done, best dev EM "
                     f"{state['best_em']:.2f} (epoch {state['best_epoch']}), "
                     f"{state['wall'] / 60:.0f} min so far, "
                     f"{_cpu_min(state['history']):.1f} CPU min")
    return lines


def _errors(docs: Sequence[dict[str, Any]], rows: Sequence[str], figure: Path | None
            ) -> list[str]:
    full = {d["row"]: d["splits"]["dev"] for d in docs if d["kind"] == "full" and d["seed"] == 0}
    present = [r for r in rows if r in full]
    if not present:
        return ["_No finished full run yet._"]
    positions = range(8)
    lines = ["Behavior accuracy (%) at each position of the gold plan (dev, seed 0):", "",
             "| row | " + " | ".join(str(p + 1) for p in positions) + " |",
             "|---|" + "---|" * len(positions)]
    for r in present:
        by = {p["position"]: p["accuracy"] for p in full[r]["by_position"]}
        lines.append(f"| {r} | " + " | ".join(f"{by.get(p, 0.0):.1f}" for p in positions) + " |")
    if figure is not None:
        lines += ["", f"![accuracy by position]({figure.name})"]
    for r in present:
        conf = full[r]["confusions"][:6]
        if conf:
            shown = ", ".join(f"{c['gold']}→{c['pred']} ({c['count']})" for c in conf)
            missed = ", ".join(f"{k} {v}" for k, v in list(full[r]["missed"].items())[:4])
            extra = ", ".join(f"{k} {v}" for k, v in list(full[r]["extra"].items())[:4])
            lines += ["", f"- **{r}**: most confused (gold→predicted): {shown}. "
                      f"Missed: {missed or '–'}. Extra: {extra or '–'}."]
    return lines


def _heatmap(plan: Table3, full: dict[str, Data], out_png: Path) -> str | None:
    """Attention of the best available graph row on a correctly planned dev example."""
    from app.translator.evaluate import decode_items
    from app.translator.store.folder import load_model

    row = next((r for r in HEATMAP_ROWS if is_model_folder(plan.model_dir(r))), None)
    if row is None:
        return None
    model, featurizer, _ = load_model(plan.model_dir(row))
    examples, maps = full["dev"]
    pool = [e for e in examples if 5 <= len(e.plan) <= 8][:300] or examples[:300]
    if not pool:
        return None
    items = featurizer.items(pool, maps)
    decoded = decode_items(model, items)
    right = [i for i, d in enumerate(decoded) if d.behaviors == pool[i].behaviors]
    pick = next((i for i in right if len(items[i].triplet_ids) >= 30), right[0] if right else 0)
    correct = "planned correctly" if pick in right else "planned wrongly"
    d, it = decoded[pick], items[pick]
    triplets = [str(t) for t in it.encoding.triplets]
    labels = [*d.behaviors, "<stop>"][: len(d.attention)]
    attention_heatmap(triplets, labels, [list(row) for row in d.attention], out_png,
                      title=f"{row}: decoder attention, dev line {pool[pick].line + 1} "
                            f"({pool[pick].map_id}, {len(triplets)} triplets)")
    return (f"![decoder attention]({out_png.name})\n\nDecoder attention (Eq. 6) of "
            f"`{row}` (seed 0, full run) on dev line {pool[pick].line + 1}, "
            f"map {pool[pick].map_id}, {correct}: "
            f"`{' '.join(d.behaviors)}`. Rows are decoding steps, columns the most "
            "attended triplets.")


def write_results(plan: Table3, docs: Sequence[dict[str, Any]], held: Sequence[str],
                  full: dict[str, Data], *, figures: bool = True) -> Path:
    """Rewrite the report; ``figures`` False keeps the PNGs from the last call."""
    out = plan.results
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = plan.report_rows
    missing = [r for r in rows if r in ROWS and not any(d["row"] == r for d in docs)]
    fig_pos, heat = _figures(plan, docs, full, figures)
    kept = _hand_written(out)
    text = [*report_header(plan, docs, held, full),
            "## Summary", "", *_summary(docs, rows), "",
            *_historical(docs, rows, findings=bool(kept)),
            "## Beside the paper", "",
            _table(docs, rows, fine=plan.fine), ]
    if missing:
        text += [f"Rows not finished yet: {', '.join(missing)}.", ""]
    if plan.fine:
        text += _baselines(full, held)
    running = _in_progress(plan)
    if running:
        text += ["Runs in progress (resumed by the same command):", "", *running, ""]
    text += ["## Plans that cannot run, and plans wrong only in their cf counts (%)", "",
             "*cf counts only*: wrong plans that are right once every run of `cf` counts as "
             "one, that is, wrong only in how many corridor steps a run takes.", "",
             "| row | run | cannot run: dev | cannot run: held-out maps | cf counts only: dev "
             "| cf counts only: held-out maps |", "|---|---|---|---|---|---|", *_shares(docs),
             "",
             "## Run times", "",
             "Wall time on the 2-core CPU, where two to four runs (`--kinds`, `--rows`) "
             "shared the two cores, one thread each; CPU time is what the run itself "
             "used." + "".join(_not_timed(rows)), "",
             *_times(plan, docs, [r for r in rows if r in RETIRED
                                  or not (ROWS[r].averaged or ROWS[r].ensemble)]), "",
             *_rebuilt(docs),
             "## Decoder attention", "", heat or "_No graph row finished yet._", "",
             "## Error analysis", "", *_errors(docs, rows, fig_pos), ""]
    out.write_text("\n".join(text) + (f"\n{kept}" if kept else ""), encoding="utf-8")
    return out


def _hand_written(report: Path) -> str:
    """The report's hand-written part (from ``FINDINGS`` to the end), kept on rewrite."""
    if not report.exists():
        return ""
    text = report.read_text(encoding="utf-8")
    at = text.find(f"\n{FINDINGS}\n")
    return text[at + 1:] if at >= 0 else ""


def _baselines(full: dict[str, Data], held: Sequence[str]) -> list[str]:
    """Two baselines beside the rows: a goal, then the shortest path to it."""
    if not full["dev"][0]:
        return []
    return ["## Baselines: a goal, then the shortest path", "",
            "On a fine-grained map a goal fixes the plan almost always, so these bound what a "
            "translator adds: the last room the instruction names by type and number, and "
            "the gold goal (the ceiling of any model that only finds the goal). Also printed "
            "by `navplan baselines`.", "",
            *baseline_table(full["train"], full["dev"], set(held)), ""]


def _figure_path(report: Path, name: str) -> Path:
    """A figure beside the report: ``results.md`` has ``name``, another report
    ``<its stem>-<name>`` (so that a second table never draws over the first's).

    >>> _figure_path(Path("docs/results.md"), "attention.png").name
    'attention.png'
    >>> _figure_path(Path("docs/results-fine.md"), "attention.png").name
    'results-fine-attention.png'
    """
    stem = "" if report.stem == "results" else f"{report.stem}-"
    return report.parent / f"{stem}{name}"


def _figures(plan: Table3, docs: Sequence[dict[str, Any]], full: dict[str, Data],
             figures: bool) -> tuple[Path | None, str | None]:
    """The position plot (its path, None when there is none) and the attention heatmap
    (its Markdown); ``figures`` False keeps the PNGs of the last call."""
    out = plan.results
    fig_pos = _figure_path(out, "position_accuracy.png")
    full_dev = {d["row"]: d["splits"]["dev"]["by_position"] for d in docs
                if d["kind"] == "full" and d["seed"] == 0}
    drawn = fig_pos.exists() and not figures
    if full_dev and figures:
        try:
            small_dev = len(full["dev"][0]) < 200
            position_accuracy_plot(full_dev, fig_pos, min_count=1 if small_dev else 20)
            drawn = True
        except ReportError:  # too few plans per position (tiny data sets)
            pass
    heat_png = _figure_path(out, "attention.png")
    heat = _heatmap(plan, full, heat_png) if full_dev and figures else None
    if heat is None and not figures and heat_png.exists():
        heat = f"![decoder attention]({heat_png.name})"
    return (fig_pos if drawn else None), heat


def _shares(docs: Sequence[dict[str, Any]]) -> list[str]:
    """Per seed-0 run: the shares of plans that cannot run and wrong only in cf counts."""
    def share(d: dict[str, Any], split: str, key: str) -> str:
        value = d["splits"].get(split, {}).get(key)
        return "–" if value is None else f"{value:.2f}"

    return sorted(f"| {_label(d['row'])} | {d['kind']} | " + " | ".join(
        share(d, s, k) for k in ("invalid", "cf_counts_only") for s in ("dev", "heldout"))
        + " |" for d in docs if d["seed"] == 0)


def _not_timed(rows: Sequence[str]) -> list[str]:
    """Why the rows that train nothing of their own have no run times."""
    kept = [ROWS[r] for r in rows if r in ROWS]
    notes = [f" `{r.name}` reuses the runs of `{r.runs}`, so it is not listed."
             for r in kept if r.averaged]
    return notes + [f" `{r.name}` joins runs of `{r.members}` (listed under that row), so it "
                    "is not listed." for r in kept if r.members]


