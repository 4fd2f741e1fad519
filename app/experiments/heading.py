"""The head of a Table 3 report: the command that rebuilds it, and what its columns mean.

The command names every option that differs from ``navplan table3``'s defaults, so
that the line can be run as it stands; the notes below it say which maps, seeds and
ensembles the records come from.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any

from app.experiments.plan import Table3, shown_path
from app.experiments.rows import default_rows

__all__ = ["report_header"]


def report_header(plan: Table3, docs: Sequence[dict[str, Any]], held: Sequence[str],
                  full: Mapping[str, tuple[Sequence[Any], Any]]) -> list[str]:
    """The report's title, the command that wrote it, and what its columns mean."""
    return [
        "# Table 3 reproduction", "",
        f"Written by `{' '.join(_command(plan))}` (Makefile: "
        f"`make {'table3-fine' if plan.fine else 'table3'}`) on "
        f"{time.strftime('%Y-%m-%d')}, on a shared 2-core CPU"
        f"{_extra_commands(docs)}. Runs are cached under "
        f"`{shown_path(plan.runs_dir)}/table3/`; rerunning the command skips finished runs and "
        "completes the rest.", "",
        f"- **dev**: trained on all of train ({len(full['train'][0])} examples, 88 maps), "
        f"early stopping on dev ({len(full['dev'][0])} examples); seed-0 models in "
        f"`{shown_path(plan.store_dir)}/<row>/` (navplan's own rows"
        f"{' for fine-grained maps only' if plan.fine else ''} in "
        f"`{shown_path(plan.model_dir(_own_row(plan)).parent)}/<row>/`).",
        f"- **seen maps / unseen maps**: trained on train without {len(held)} held-out maps "
        f"({', '.join(held)}; `random.Random({plan.heldout_seed})`), early stopping on dev "
        "without them; *seen maps* is that dev, *unseen maps* every train and dev example "
        "of the held-out maps (our stand-in for test-new).",
        f"- Seeds: {_seed_note(docs)} Cells over several seeds give mean ± sample std; "
        "a cell of one seed carries no ± (no spread measured).",
        *_ensemble_note(docs),
        _goal_match_note(fine=plan.fine), ""]


def _own_row(plan: Table3) -> str:
    """A row of navplan's own for the table's kind of map (where such rows keep models)."""
    return "edge-pointer-fine" if plan.fine else "edge-pointer"


def _goal_match_note(*, fine: bool) -> str:
    if fine:
        return ("- Maps: the fine-grained maps of `--maps`; gold plans stay in place notation "
                "and each step must reach the place it names. Goal Match: 1 when the plan "
                "runs and ends in the gold goal's place (a plan ends at one node there).")
    return ("- Goal Match: 1 only when the plan runs and the gold goal is the only node it can "
            "end at (a behavior plan that fits several places on these place-level maps "
            "scores 0).")


def _ensemble_note(docs: Sequence[dict[str, Any]]) -> list[str]:
    """A line for each ensemble row with a record: which runs it joins."""
    seen: dict[str, dict[str, Any]] = {d["row"]: d["members"] for d in docs if "members" in d}
    return [f"- `{row}` is one model, not a mean over seeds: the runs of `{m['row']}` with "
            f"seeds {', '.join(map(str, m['seeds']))} planning together "
            "(see [translator.md](translator.md)), so its cells carry no ±."
            for row, m in seen.items()]


def _extra_seeds(docs: Sequence[dict[str, Any]]) -> list[tuple[list[int], tuple[str, ...], str]]:
    """(seeds, rows, kind) of the records beyond seed 0: seeds with the same rows of one
    kind together, so that each entry is one command that made exactly those records."""
    by_run: dict[tuple[int, str], set[str]] = {}
    for d in docs:
        if d["seed"] != 0:
            by_run.setdefault((d["seed"], d["kind"]), set()).add(d["row"])
    grouped: dict[tuple[tuple[str, ...], str], list[int]] = {}
    for (seed, kind), rows in sorted(by_run.items()):
        grouped.setdefault((tuple(sorted(rows)), kind), []).append(seed)
    return sorted(((seeds, rows, kind) for (rows, kind), seeds in grouped.items()),
                  key=lambda e: (e[2], e[0]))


def _extra_commands(docs: Sequence[dict[str, Any]]) -> str:
    """The commands that made the records of seeds beyond 0 (none: empty)."""
    cmds = ["`navplan table3" + "".join(f" --seeds {s}" for s in seeds)
            + "".join(f" --rows {r}" for r in rows) + f" --kinds {kind}`"
            for seeds, rows, kind in _extra_seeds(docs)]
    return f", with the runs of {' and '.join(cmds)} beside its own" if cmds else ""


def _seed_note(docs: Sequence[dict[str, Any]]) -> str:
    extra = _extra_seeds(docs)
    if not extra:
        return "0 for every run; the CPU budget allowed one seed per run."
    parts = [f"{' and '.join(map(str, seeds))} for the {kind} runs of {', '.join(rows)}"
             for seeds, rows, kind in extra]
    return ("0 for every run, and " + "; ".join(parts) + ": the comparisons where the "
            "margins are small enough to need a spread.")


def _command(plan: Table3) -> list[str]:
    cmd = ["navplan", "table3"]
    for s in plan.seeds:
        cmd += ["--seeds", str(s)]
    if tuple(plan.rows) != default_rows(plan.fine):
        for r in plan.rows:
            cmd += ["--rows", r]
    if plan.max_epochs is not None:
        cmd += ["--epochs", str(plan.max_epochs)]
    if plan.maps_dir is not None:
        cmd += ["--maps", shown_path(plan.maps_dir)]
    if (limit := dict(plan.model_changes).get("max_triplets")) is not None:
        cmd += ["--max-triplets", str(limit)]
    defaults: dict[str, Any] = {f.name: f.default for f in fields(Table3)}
    for flag, name in (("--runs", "runs_dir"), ("--store", "store_dir"), ("--out", "results")):
        if shown_path(getattr(plan, name)) != shown_path(defaults[name]):
            cmd += [flag, shown_path(getattr(plan, name))]
    return cmd
