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
    """Load each map once, from JSON, falling back to its first ``.graph`` line."""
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
    graph_lines = _read_lines(graph_path) if graph_path.exists() else None
    map_ids = [m.strip() for m in columns["map"]]
    maps = load_maps(maps_root, map_ids, graph_lines)
    graphs = {k: BehavioralGraph(v) for k, v in maps.items()}
    examples = []
    for i in range(n):
        start, plan = parse_answer(columns["answer"][i])
        ex = Example(split, i, map_ids[i], start, columns["instruction"][i].strip(), plan)
        if verify:
            try:
                graphs[ex.map_id].execute(ex.start, ex.plan)
            except PlanError as err:
                raise DatasetError(f"{split}.answer line {i + 1}: {err}") from err
        examples.append(ex)
    return examples, maps


def write_split(data_dir: str | Path, split: str, examples: Sequence[Example],
                maps: dict[str, NavMap]) -> None:
    """Write examples in the dataset layout (used for held-out splits and fixtures)."""
    root = Path(data_dir)
    (root / "maps").mkdir(parents=True, exist_ok=True)
    files = {
        "instruction": [ex.instruction for ex in examples],
        "answer": [format_answer(ex.start, ex.plan) for ex in examples],
        "map": [ex.map_id for ex in examples],
        "graph": [format_triplets(maps[ex.map_id]) for ex in examples],
    }
    for suffix, lines in files.items():
        (root / f"{split}.{suffix}").write_text("\n".join(lines) + "\n", encoding="utf-8")
    for map_id in {ex.map_id for ex in examples}:
        doc = maps[map_id].model_dump(exclude_none=True)
        (root / "maps" / f"{map_id}.json").write_text(json.dumps(doc, indent=1), encoding="utf-8")
