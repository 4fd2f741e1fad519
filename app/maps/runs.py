"""Corridor runs of a plan: how many ``cf`` loops lie between entering a corridor and leaving it.

A place-level corridor is one node with a ``cf`` self-loop, so the count of
loops between the edge that entered it (the *entry*, or the start) and the edge
that leaves it (the *exit*) is what a plan says and the map cannot. The route
memory of the translator learns these counts, and a map's driven routes give
them; this module reads them off plans and checks that a map's routes agree.

>>> corridor_runs("O-1", [("ool", "C-1"), ("cf", "C-1"), ("cf", "C-1"), ("iol", "R-2")],
...               corridors={"C-1"})
[('O-1 ool C-1', 'C-1 iol R-2', 2)]
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from app.maps.fingerprints import per_object
from app.maps.schema import NavMap

__all__ = ["CF", "corridor_runs", "corridors", "entry_of_start", "route_disagreements",
           "run_edge"]

CF = "cf"


def run_edge(source: str, behavior: str, target: str) -> str:
    """The name of an edge as a run's entry or exit: ``"O-1 ool C-1"``."""
    return f"{source} {behavior} {target}"


def entry_of_start(start: str) -> str:
    """The entry name of a run that begins at the start node (no edge came before)."""
    return f"^ {start}"


def corridors(navmap: NavMap) -> set[str]:
    """The nodes with a ``cf`` self-loop."""
    return {e.source for e in navmap.edges if e.behavior == CF and e.source == e.target}


def corridor_runs(start: str, plan: Sequence[tuple[str, str]], *, corridors: Iterable[str]
                  ) -> list[tuple[str, str, int]]:
    """(entry, exit, count of cf loops between them) for every exit from a corridor;
    ``plan`` is (behavior, node reached) per step."""
    corridor_set = set(corridors)
    here, entry, run, out = start, entry_of_start(start), 0, []
    for behavior, target in plan:
        if behavior == CF and target == here:
            run += 1
            continue
        exit_ = run_edge(here, behavior, target)
        if here in corridor_set:
            out.append((entry, exit_, run))
        entry, run, here = exit_, 0, target
    return out


@per_object
def route_runs(navmap: NavMap) -> list[tuple[int, str, str, int]]:
    """(route, entry, exit, count of cf steps between them) for every corridor run of the
    map's driven routes, in order."""
    halls = corridors(navmap)
    out: list[tuple[int, str, str, int]] = []
    for i, route in enumerate(navmap.routes or ()):
        tokens = route.tokens()
        steps = list(zip(tokens[1::2], tokens[2::2], strict=True))
        out.extend((i, entry, exit_, run)
                   for entry, exit_, run in corridor_runs(tokens[0], steps, corridors=halls))
    return out


def route_disagreements(navmap: NavMap) -> list[tuple[int, int, str, str, int, int]]:
    """Pairs of driven routes that give one (entry, exit) two counts: (first route, other
    route, entry, exit, its count, the other's count), one per pair of (entry, exit)."""
    first: dict[tuple[str, str], tuple[int, int]] = {}
    out = []
    reported: set[tuple[str, str]] = set()
    for i, entry, exit_, run in route_runs(navmap):
        seen = first.setdefault((entry, exit_), (i, run))
        if seen[1] != run and (entry, exit_) not in reported:
            reported.add((entry, exit_))
            out.append((seen[0], i, entry, exit_, seen[1], run))
    return out
