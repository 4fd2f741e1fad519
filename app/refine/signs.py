"""Positions along the corridors, choosing the signs that the other constraints leave open.

Runs whose headings no door or turn ties together form separate *sign components*:
each could be flipped as a whole (every run in it driven the other way, every door on
the other side) without breaking a door or a turn. Where runs of several components
meet in one corridor, their cf counts decide: the flips tried are those of the
components that share corridors, and of the sets under which every count adds up the
one with the shortest corridors is kept (the first such, all unflipped first). A cluster
too large to search whole is settled one component at a time, in the same way.

>>> from app.refine.constraints import Reason
>>> edges = [SignChoice(("door", "A", "C"), ("door", "B", "C"), 2, "k1", Reason(0, "A-B")),
...          SignChoice(("door", "B", "C"), ("door", "A", "C"), 2, "k2", Reason(1, "B-A"))]
>>> flipped, places = choose_signs(edges)
>>> flipped, places.difference(("door", "A", "C"), ("door", "B", "C"))
({'k1': 0, 'k2': 1}, 2)
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from itertools import product

from app.refine.constraints import Contradiction, Potentials, Reason
from app.refine.errors import RouteConflict
from app.refine.routes import Attachment

__all__ = ["MAX_SEARCHED", "MAX_WORK", "SignChoice", "choose_signs"]

# Components searched together at most (2**11 sets of flips), and edges placed in all over
# the sets tried; a larger cluster is settled one component at a time.
MAX_SEARCHED = 12
MAX_WORK = 400_000


@dataclass(frozen=True)
class SignChoice:
    """``position(exit) - position(entry) = diff`` unless ``component`` is flipped."""

    entry: Attachment
    exit: Attachment
    diff: int
    component: Hashable | None
    reason: Reason


class _Sets:
    """Plain union-find."""

    def __init__(self) -> None:
        self.parent: dict[Hashable, Hashable] = {}

    def find(self, x: Hashable) -> Hashable:
        self.parent.setdefault(x, x)
        while self.parent[x] != x:
            self.parent[x] = self.parent[self.parent[x]]
            x = self.parent[x]
        return x

    def union(self, a: Hashable, b: Hashable) -> None:
        self.parent[self.find(b)] = self.find(a)


def _clusters(edges: Sequence[SignChoice]) -> list[tuple[list[Hashable], list[SignChoice]]]:
    """Sign components whose runs meet in a corridor, with the edges they bear on."""
    groups = _Sets()
    for e in edges:
        groups.union(e.entry, e.exit)
    comps = _Sets()
    anchor: dict[Hashable, Hashable] = {}  # position group -> a component in it
    for e in edges:
        if e.component is None:
            continue
        comps.find(e.component)
        g = groups.find(e.entry)
        if g in anchor:
            comps.union(anchor[g], e.component)
        else:
            anchor[g] = e.component
    order: dict[Hashable, list[Hashable]] = {}
    bearing: dict[Hashable, list[SignChoice]] = {}
    for e in edges:
        g = groups.find(e.entry)
        key = comps.find(anchor[g]) if g in anchor else ("free", g)
        members = order.setdefault(key, [])
        if e.component is not None and e.component not in members:
            members.append(e.component)
        bearing.setdefault(key, []).append(e)
    return [(order[k], bearing[k]) for k in order]


def _place(edges: Sequence[SignChoice], flips: dict[Hashable, int],
           into: Potentials[Attachment]) -> None:
    for e in edges:
        flip = flips.get(e.component, 0) if e.component is not None else 0
        into.add(e.entry, e.exit, -e.diff if flip else e.diff, e.reason)


def _span(edges: Sequence[SignChoice], flips: dict[Hashable, int]) -> int | None:
    """The summed length of the groups these flips give; None where a count disagrees."""
    places: Potentials[Attachment] = Potentials(0)
    try:
        _place(edges, flips, places)
    except Contradiction:
        return None
    ends: dict[Attachment, tuple[int, int]] = {}
    for e in edges:
        for att in (e.entry, e.exit):
            root, at = places.find(att)
            low, high = ends.get(root, (at, at))
            ends[root] = (min(low, at), max(high, at))
    return sum(high - low for low, high in ends.values())


def _distinct(edges: Sequence[SignChoice]) -> list[SignChoice]:
    """One edge per (entry, exit, diff, component): routes driven again add nothing."""
    seen: dict[tuple[Attachment, Attachment, int, Hashable | None], SignChoice] = {}
    for e in edges:
        seen.setdefault((e.entry, e.exit, e.diff, e.component), e)
    return list(seen.values())


def _greedy(members: list[Hashable], edges: Sequence[SignChoice]) -> dict[Hashable, int]:
    """Each component in turn given the flip that keeps the counts so far consistent and
    the corridors shortest: for clusters too large to search whole."""
    flips: dict[Hashable, int] = {}
    for member in members:
        best: tuple[int, int] | None = None
        for flip in (0, 1):
            trial = {**flips, member: flip}
            known = [e for e in edges if e.component is None or e.component in trial]
            span = _span(known, trial)
            if span is not None and (best is None or span < best[0]):
                best = (span, flip)
        flips[member] = best[1] if best else 0
    return flips


def _search(members: list[Hashable], edges: Sequence[SignChoice]) -> dict[Hashable, int]:
    """The flips under which every count adds up, the most compact first (the shortest
    corridors: doors the routes leave unordered are taken to be near each other)."""
    none = dict.fromkeys(members, 0)
    if len(members) == 1:
        return none
    edges = _distinct(edges)
    if len(members) > MAX_SEARCHED or 2 ** (len(members) - 1) * len(edges) > MAX_WORK:
        return _greedy(members, edges)
    best, best_span = none, None
    for bits in product((0, 1), repeat=len(members) - 1):
        flips = dict(zip(members, (0, *bits), strict=True))
        span = _span(edges, flips)
        if span is not None and (best_span is None or span < best_span):
            best, best_span = flips, span
    return best  # where nothing fits, placing them unflipped names the contradiction


def choose_signs(edges: Sequence[SignChoice]
                 ) -> tuple[dict[Hashable, int], Potentials[Attachment]]:
    """The flip of each sign component (1 flipped) and the positions it gives."""
    flipped: dict[Hashable, int] = {}
    places: Potentials[Attachment] = Potentials(0)
    for members, bearing in _clusters(edges):
        flips = _search(members, bearing)
        flipped.update(flips)
        try:
            _place(bearing, flips, places)
        except Contradiction as err:
            raise RouteConflict("the cf counts between these doors and junctions do not add "
                                "up", err.reasons) from None
    return flipped, places
