"""Route memory: how many ``cf`` loops lie between two edges of a map seen in training.

On these place-level maps a corridor is one node with a ``cf`` self-loop, so the
map cannot say how many ``cf`` steps separate the door the robot came out of
from the turn or door it takes next. The building can: the count depends on
where the robot enters the corridor (the *entry* edge, or the start) and where
it leaves it (the *exit* edge), and across all of train no (map, entry, exit)
triple is ever followed by two different counts. So routes driven in training
teach those counts, and the edge pointer reads them for a map it knows: as an
input to the choice of exit edge ("the third door", "turn at the end"), and as
the count itself once the exit is chosen.

A :class:`RouteTable` holds, per hashed (map, entry, exit), the count and how
many training runs support it. Keys whose runs disagree are dropped. Training
leaves each example's own runs out of what it reads (a count that only this
example supports is unknown to it), so that the model learns to plan the
unknown pairs that a new route will bring. The table travels with the weights
as two fixed-size buffers (:meth:`RouteTable.to_tensors`); a map the model has
not seen, or one whose structure changed, finds no entries.

A map can also bring its own: the routes driven on it (``NavMap.routes``, in
the plan notation) give counts the same way, without any training, and they
take precedence over what training taught (:func:`driven_counts`). A handful of
routes per corridor is what turns a new building into a known one.

>>> from app.data.dataset import Step
>>> run_pairs("O-1", [Step("ool", "C-1"), Step("cf", "C-1"), Step("cf", "C-1"),
...                   Step("iol", "R-2")], corridors={"C-1"})
[('O-1 ool C-1', 'C-1 iol R-2', 2)]
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Iterable, Mapping, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field

import numpy as np

from app.data.dataset import Example, Step, parse_answer
from app.graph.behavioral import BehavioralGraph
from app.graph.triplets import TripletEncoding
from app.maps.runs import CF, corridor_runs, corridors, entry_of_start, run_edge
from app.translator.decoding.runtokens import MAX_RUN

__all__ = ["ROUTE_CAPACITY", "KnownCounts", "RouteTable", "driven_counts", "entry_of_start",
           "route_key", "run_pairs"]

ROUTE_CAPACITY = 32768  # (map, entry, exit) keys a model can remember


def route_key(map_key: int, entry: str, exit_: str) -> int:
    """A signed 64-bit hash of (map, entry, exit), stable across processes."""
    digest = hashlib.blake2b(f"{map_key}|{entry}|{exit_}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little", signed=True)


def run_pairs(start: str, plan: Sequence[Step], *, corridors: Iterable[str]
              ) -> list[tuple[str, str, int]]:
    """(entry, exit, count of cf loops between them) for every exit from a corridor."""
    return corridor_runs(start, [(s.behavior, s.target) for s in plan], corridors=corridors)


def _consistent(runs: Iterable[tuple[int, int]]) -> tuple[dict[int, int], dict[int, int]]:
    """Counts and support of (route key, count) observations; keys that disagree dropped."""
    seen: dict[int, set[int]] = {}
    support: dict[int, int] = {}
    for key, run in runs:
        seen.setdefault(key, set()).add(run)
        support[key] = support.get(key, 0) + 1
    counts = {k: next(iter(v)) for k, v in seen.items() if len(v) == 1}
    return counts, {k: support[k] for k in counts}


def driven_counts(graph: BehavioralGraph, map_key: int) -> Mapping[int, int]:
    """Route key → cf count from the routes driven on the map (``NavMap.routes``)."""
    routes = graph.map.routes
    if not routes:
        return {}
    return _driven(map_key, frozenset(corridors(graph.map)), tuple(r.plan for r in routes))


@functools.lru_cache(maxsize=256)
def _driven(map_key: int, corridors: frozenset[str], plans: tuple[str, ...]
            ) -> Mapping[int, int]:
    def runs() -> Iterable[tuple[int, int]]:
        for plan in plans:
            start, steps = parse_answer(plan)
            for entry, exit_, run in run_pairs(start, steps, corridors=corridors):
                yield route_key(map_key, entry, exit_), run
    return _consistent(runs())[0]


@dataclass(frozen=True)
class KnownCounts:
    """The known counts of one map and start, as the cells of an ``(L + 1, L)`` matrix.

    The cell [1 + entry, exit] holds 1 + the count, every other cell 0 (unknown).
    Row 0 is the start (no entry edge yet). Only exits from a corridor with a
    ``cf`` loop are filled, never the loop itself. The cells are stored sparsely,
    each with its route key, so that :meth:`cells` can leave keys out cheaply.
    """

    size: int  # L
    rows: tuple[int, ...]
    cols: tuple[int, ...]
    values: tuple[int, ...]  # 1 + the count
    keys: tuple[int, ...]  # the route key of each cell

    def cells(self, leave_out: AbstractSet[int] = frozenset()
              ) -> tuple[list[int], list[int], list[int]]:
        """Rows, columns and values of the known cells whose key is not in ``leave_out``."""
        if not leave_out:
            return list(self.rows), list(self.cols), list(self.values)
        keep = [i for i, k in enumerate(self.keys) if k not in leave_out]
        return ([self.rows[i] for i in keep], [self.cols[i] for i in keep],
                [self.values[i] for i in keep])

    def without(self, leave_out: AbstractSet[int] = frozenset()) -> np.ndarray:
        """The dense matrix ``(L + 1, L)`` int64, with the keys in ``leave_out`` unknown."""
        out = np.zeros((self.size + 1, max(self.size, 1)), dtype=np.int64)
        rows, cols, values = self.cells(leave_out)
        if rows:
            out[rows, cols] = values
        return out

    @property
    def matrix(self) -> np.ndarray:
        return self.without()


@dataclass
class RouteTable:
    """Hashed (map, entry, exit) → cf count, with the number of runs behind each."""

    counts: dict[int, int] = field(default_factory=dict)
    support: dict[int, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.counts)

    @classmethod
    def build(cls, examples: Iterable[Example], graphs: Mapping[str, BehavioralGraph],
              map_key: Mapping[str, int]) -> RouteTable:
        """From training examples; ``map_key`` gives each map id its structure key."""
        def runs() -> Iterable[tuple[int, int]]:
            for ex in examples:
                graph = graphs[ex.map_id]
                for entry, exit_, run in run_pairs(ex.start, ex.plan,
                                                   corridors=corridors(graph.map)):
                    yield route_key(map_key[ex.map_id], entry, exit_), run
        return cls(*_consistent(runs()))

    def own_keys(self, example: Example, graph: BehavioralGraph, map_key: int) -> set[int]:
        """Keys that only ``example`` supports: what leaving it out makes unknown."""
        keys = [route_key(map_key, a, b)
                for a, b, _ in run_pairs(example.start, example.plan,
                                         corridors=corridors(graph.map))]
        return {k for k in keys if self.support.get(k, 0) <= keys.count(k)}

    def known(self, graph: BehavioralGraph, encoding: TripletEncoding, start: str,
              map_key: int) -> KnownCounts:
        """The known counts between the encoding's edges (see :class:`KnownCounts`): the
        map's driven routes first, then what training taught."""
        steps = encoding.steps
        cells: list[tuple[int, int, int, int]] = []  # row, col, 1 + count, key
        driven = driven_counts(graph, map_key)
        if not self.counts and not driven:
            return KnownCounts(len(steps), (), (), (), ())
        halls = corridors(graph.map)
        names = [run_edge(*step) for step in steps]
        loop = [b == CF and a == c for a, b, c in steps]
        into: dict[str, list[int]] = {}
        for i, (_, _, target) in enumerate(steps):
            if not loop[i]:
                into.setdefault(target, []).append(i)
        for j, (here, _, _) in enumerate(steps):
            if here not in halls or loop[j]:
                continue
            entries = [(1 + i, names[i]) for i in into.get(here, [])]
            if here == start:
                entries.append((0, entry_of_start(start)))
            for row, entry in entries:
                key = route_key(map_key, entry, names[j])
                count = driven.get(key, self.counts.get(key))
                if count is not None and count <= MAX_RUN:  # longer: the model reads none
                    cells.append((row, j, 1 + count, key))
        rows, cols, values, keys = zip(*cells, strict=True) if cells else ((), (), (), ())
        return KnownCounts(len(steps), rows, cols, values, keys)

    def to_arrays(self, capacity: int = ROUTE_CAPACITY
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``keys`` (int64), ``counts`` and ``support`` (int32), each ``(capacity,)``;
        unused slots count -1. The model keeps them as buffers beside its weights."""
        if len(self.counts) > capacity:
            raise ValueError(f"the route memory holds {capacity} (map, entry, exit) keys; "
                             f"training produced {len(self.counts)}")
        keys = np.zeros(capacity, dtype=np.int64)
        counts = np.full(capacity, -1, dtype=np.int32)
        support = np.zeros(capacity, dtype=np.int32)
        items = sorted(self.counts.items())
        n = len(items)
        if n:
            keys[:n] = [k for k, _ in items]
            counts[:n] = [c for _, c in items]
            support[:n] = [self.support.get(k, 0) for k, _ in items]
        return keys, counts, support

    @classmethod
    def from_arrays(cls, keys: np.ndarray, counts: np.ndarray, support: np.ndarray
                    ) -> RouteTable:
        used = np.asarray(counts) >= 0
        rows = zip(np.asarray(keys)[used].tolist(), np.asarray(counts)[used].tolist(),
                   np.asarray(support)[used].tolist(), strict=True)
        table = cls()
        for k, c, n in rows:
            table.counts[int(k)] = int(c)
            table.support[int(k)] = int(n)
        return table
