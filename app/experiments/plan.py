"""What one ``navplan table3`` call covers, and where its runs, models and report go.

Shared by the runner (:mod:`app.experiments.table3`) and the report
(:mod:`app.experiments.results`), so that neither imports the other's caller.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.experiments.rows import GROUPS, RETIRED, ROWS, TABLE3, row
from app.translator.config import TrainConfig

__all__ = ["Table3", "shown_path"]


@dataclass(frozen=True)
class Table3:
    data_dir: Path
    maps_dir: Path | None = None  # the maps to train and score on; None: DATA/maps
    runs_dir: Path = Path("runs")
    results: Path = Path("docs/results.md")
    store_dir: Path = Path("model_store/table3")
    rows: tuple[str, ...] = tuple(ROWS)
    seeds: tuple[int, ...] = (0,)
    heldout_maps: int = 10  # of the 88 training maps
    heldout_seed: int = 0
    max_epochs: int | None = None
    kinds: tuple[str, ...] = ("full", "heldout")  # one per process to use both cores
    train_config: TrainConfig = field(default_factory=TrainConfig)
    model_changes: tuple[tuple[str, Any], ...] = ()  # e.g. small sizes for tests

    @property
    def fine(self) -> bool:
        """Whether the table is on maps of its own (``--maps``, the fine-grained ones)."""
        return self.maps_dir is not None

    @property
    def whole(self) -> bool:
        """Whether the plan covers every place-level row (the report then shows the retired
        ones too: they were place-level rows)."""
        return not self.fine and set(GROUPS["all"]) <= set(self.rows)

    @property
    def report_rows(self) -> tuple[str, ...]:
        """The rows the report shows, in report order: the plan's, and on a whole table
        the retired rows beside them (their records are historical)."""
        return tuple(r.name for r in TABLE3 if r.name in self.rows
                     or (self.whole and r.name in RETIRED))

    def run_dir(self, name: str, seed: int, kind: str) -> Path:
        """The cache folder of one training run (checkpoint, ``done.json``, ``eval.json``)."""
        return self.runs_dir / "table3" / name / f"s{seed}" / kind

    def model_dir(self, name: str) -> Path:
        """Where a row's final model goes: the paper's rows under ``store_dir``; navplan's
        own models beside that folder, where the service finds them.
        On maps of the table's own (``maps_dir``), a row made for both kinds of map stays
        under ``store_dir``, so that it does not replace the place-level model of the same
        name; a row for fine-grained maps only goes beside it."""
        r = row(name)
        if r.paper or (self.fine and not r.fine_only):
            return self.store_dir / name
        return self.store_dir.parent / name


def shown_path(path: Path) -> str:
    """A path as the report shows it: relative to the working directory when inside it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)
