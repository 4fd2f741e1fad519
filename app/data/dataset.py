"""Reader for the dataset layout: ``<split>.instruction/.answer/.map/.graph`` plus ``maps/``.

Each line of the four split files is one example. The map comes from
``maps/<id>.json`` when present, otherwise from the example's ``.graph`` line.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from app.errors import InputError
from app.graph.behavioral import BehavioralGraph, PlanError, Step
from app.maps.notation import format_triplets, map_from_triplets
from app.maps.schema import NavMap
from app.maps.validate import MapInvalid, load_map

__all__ = ["DEFAULT_DATA_DIR", "DatasetError", "Example", "format_answer", "load_split",
           "parse_answer"]

DEFAULT_DATA_DIR = Path(__file__).resolve().parents[2].parent / "shared/data/behavioral-navigation"
SUFFIXES = ("instruction", "answer", "map")


class DatasetError(InputError):
    """A dataset file is missing or a line in it cannot be read."""


@dataclass(frozen=True)
class Example:
    split: str
    line: int  # 0-based line number in the split files
    map_id: str
    start: str
    instruction: str
    plan: tuple[Step, ...]

    @property
    def behaviors(self) -> list[str]:
        return [s.behavior for s in self.plan]

    @property
    def goal(self) -> str:
        return self.plan[-1].target if self.plan else self.start


def parse_answer(answer: str) -> tuple[str, tuple[Step, ...]]:
    """``O-3 ool C-2 cf C-2`` → start ``O-3`` and the steps ``(ool, C-2), (cf, C-2)``."""
    tokens = answer.split()
    if len(tokens) % 2 != 1:
        raise DatasetError(f"answer must alternate node behavior node ...: {answer!r}")
    steps = tuple(Step(tokens[i], tokens[i + 1]) for i in range(1, len(tokens), 2))
    return tokens[0], steps


def format_answer(start: str, plan: Sequence[Step]) -> str:
    """The inverse of :func:`parse_answer`: ``O-3 ool C-2 cf C-2``."""
    return " ".join([start, *(f"{s.behavior} {s.target}" for s in plan)])


def _read_lines(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="utf-8").splitlines()
    except OSError as err:
        raise DatasetError(f"cannot read {path}: {err}") from err


def load_maps(maps_dir: Path, ids: Sequence[str], graph_lines: Sequence[str] | None = None
              ) -> dict[str, NavMap]:
    """Load each map once, from JSON, falling back to its first ``.graph`` line when
    ``graph_lines`` are given."""
    maps: dict[str, NavMap] = {}
    for i, map_id in enumerate(ids):
        if map_id in maps:
            continue
        path = maps_dir / f"{map_id}.json"
        try:
            if path.exists():
                maps[map_id] = load_map(path)
            elif graph_lines is not None:
                maps[map_id] = map_from_triplets(map_id, graph_lines[i])
            else:
                raise DatasetError(f"no map file {path} and no .graph file for {map_id!r}")
        except MapInvalid as err:
            raise DatasetError(f"map {map_id!r}: {err}") from err
    return maps


def load_split(data_dir: str | Path, split: str, *, maps_dir: str | Path | None = None,
               verify: bool = True) -> tuple[list[Example], dict[str, NavMap]]:
    """All examples of a split and the maps they use.

    With ``verify`` every gold plan is executed on its map and a failure raises
    :class:`DatasetError` naming the line.
    """
    root = Path(data_dir)
    maps_root = Path(maps_dir) if maps_dir is not None else root / "maps"
    columns = {s: _read_lines(root / f"{split}.{s}") for s in SUFFIXES}
    n = len(columns["instruction"])
    if any(len(c) != n for c in columns.values()):
        sizes = ", ".join(f"{s}={len(c)}" for s, c in columns.items())
        raise DatasetError(f"split {split!r} files differ in length: {sizes}")
    graph_path = root / f"{split}.graph"
    # A maps folder named on purpose must hold every map; the .graph lines are place-level.
    graph_lines = (_read_lines(graph_path) if graph_path.exists() and maps_dir is None
                   else None)
    map_ids = [m.strip() for m in columns["map"]]
    maps = load_maps(maps_root, map_ids, graph_lines)
    graphs = {k: BehavioralGraph(v) for k, v in maps.items()}
    examples = []
    for i in range(n):
        start, plan = parse_answer(columns["answer"][i])
        graph = graphs[map_ids[i]]
        if verify or graph.fine:  # on a fine map the places are lifted to its nodes
            try:
                plan = tuple(graph.lift(start, plan))
            except PlanError as err:
                raise DatasetError(f"{root / split}.answer line {i + 1} (map "
                                   f"{map_ids[i]!r}): {err}") from err
        examples.append(Example(split, i, map_ids[i], start,
                                columns["instruction"][i].strip(), plan))
    return examples, maps


def write_split(data_dir: str | Path, split: str, examples: Sequence[Example],
                maps: dict[str, NavMap]) -> None:
    """Write examples in the dataset layout (used for held-out splits and fixtures)."""
    root = Path(data_dir)
    (root / "maps").mkdir(parents=True, exist_ok=True)
    graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
    files = {
        "instruction": [ex.instruction for ex in examples],
        "answer": [format_answer(ex.start, [Step(s.behavior, graphs[ex.map_id].place(s.target))
                                            for s in ex.plan]) for ex in examples],
        "map": [ex.map_id for ex in examples],
        "graph": [format_triplets(maps[ex.map_id]) for ex in examples],
    }
    for suffix, lines in files.items():
        (root / f"{split}.{suffix}").write_text("\n".join(lines) + "\n", encoding="utf-8")
    for map_id in {ex.map_id for ex in examples}:
        doc = maps[map_id].model_dump(exclude_none=True)
        (root / "maps" / f"{map_id}.json").write_text(json.dumps(doc, indent=1), encoding="utf-8")
