"""Doors counted after a landmark: "take the second door on your right after the printer".

On a fine-grained map a corridor is a line of positions, so a door that an instruction
counts from a landmark can be found: walk on from where the landmark is passed and count
the doors on the side named. :func:`door_count` reads the count from the last sentence.
:func:`map_corridors` gathers how the doors follow one another along each corridor, and
:meth:`Corridors.steps_past` the steps that pass a mark, where a count starts:

- a mark on an edge between two corridor positions is passed by that step, and a door
  at its far end is after the landmark;
- a mark on a door (the edge into or out of a room) is passed by the step that walks on
  from that door, in either heading, so that door itself is not counted.

>>> door_count("Walk past the vase and take the second door on your right")
(2, 'right')
>>> door_count("Enter the next room after the printer")
(1, None)
>>> door_count("Walk past the shoes, turn left at the end, and take the first door") is None
True
>>> door_count("Take the second door on your right") is None  # counted from no landmark
True
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from app.maps.fingerprints import per_object
from app.maps.schema import ROOM_TYPES, NavMap

__all__ = ["AFTER_WORDS", "DOOR_SIDES", "LAST", "ORDINALS", "ORDINAL_NAMES", "SIDE_AFTER",
           "Corridors", "door_count", "map_corridors"]

LAST = -1  # the count of "the last door": the last on its side before the corridor ends
ORDINALS = {"first": 1, "next": 1, "1st": 1, "second": 2, "2nd": 2, "third": 3, "3rd": 3,
            "fourth": 4, "4th": 4, "fifth": 5, "5th": 5, "last": LAST}
ORDINAL_NAMES = {1: "first", 2: "second", 3: "third", 4: "fourth", 5: "fifth", LAST: "last"}
COUNTED = re.compile(r"\b(" + "|".join(ORDINALS)
                     + r")\s+(?:door|doorway|entrance|opening|room|one)s?\b", re.IGNORECASE)
SIDE_AFTER = re.compile(r"\s+(?:on|to)\s+(?:your|the)\s+(left|right)\b", re.IGNORECASE)
AFTER_WORDS = ("after", "past", "beyond", "pass", "passes", "passed", "passing")
AFTER = re.compile(r"\b(" + "|".join(AFTER_WORDS) + r")\b", re.IGNORECASE)
TURN = re.compile(r"\b(turn(?:s|ed|ing)?|corner|end of)\b", re.IGNORECASE)
DOOR_SIDES = {"iol": "left", "ior": "right"}
OTHER_SIDE = {"left": "right", "right": "left"}


def door_count(sentence: str) -> tuple[int, str | None] | None:
    """The ordinal of the door ``sentence`` counts after a landmark ("the second door"),
    with the side said right after it ("on your left"), or None: where it names no
    ordinal door, says no after (past, beyond, passing), or turns after it says so (the
    count would start round a corner)."""
    counted, after = COUNTED.search(sentence), AFTER.search(sentence)
    if counted is None or after is None or TURN.search(sentence, after.end()):
        return None
    side = SIDE_AFTER.match(sentence, counted.end())
    return ORDINALS[counted.group(1).lower()], side.group(1).lower() if side else None


@dataclass(frozen=True)
class Corridors:
    """One map's corridors for counting doors: ``ahead`` the position a ``cf`` step leads
    to, ``doors`` the rooms whose doors open on each side of a position, ``rooms`` their
    places, and ``facing`` each door's position facing the other way."""

    ahead: dict[str, str]
    doors: dict[tuple[str, str], tuple[str, ...]]  # (position, side) -> rooms
    rooms: dict[str, str]  # room node -> its place
    facing: dict[tuple[str, str], str]  # (position, room) -> the position facing back

    def steps_past(self, source: str, target: str, side: str
                   ) -> list[tuple[str, str, str]]:
        """The steps that pass a landmark on ``side`` of the edge ``source`` -> ``target``,
        each with the side a robot taking it sees the landmark on: that edge, between two
        corridor positions; on a door, the steps that walk on from it in either heading
        (facing back, the landmark is on the other side); none on a place-level map,
        where no edge is between positions."""
        if source not in self.rooms and target not in self.rooms:
            return [(source, target, side)] if self.ahead else []
        room, position = (target, source) if target in self.rooms else (source, target)
        if position in self.rooms:
            return []
        back = self.facing.get((position, room))
        both = [(position, side), *([(back, OTHER_SIDE[side])] if back is not None else [])]
        return [(p, self.ahead[p], on) for p, on in both if p in self.ahead]

    def door(self, start: str, side: str, count: int) -> str | None:
        """The room of the ``count``-th door on ``side`` from position ``start`` on
        (``start`` included), walking ``cf`` steps, or of the last one where ``count`` is
        :data:`LAST`; None where the corridor ends first."""
        here: str | None = start
        seen: set[str] = set()
        last = None
        while here is not None and here not in seen:
            seen.add(here)
            rooms = self.doors.get((here, side), ())
            if 0 < count <= len(rooms):
                return rooms[count - 1]
            count -= len(rooms) if count > 0 else 0
            last = rooms[-1] if rooms else last
            here = self.ahead.get(here)
        return last if count == LAST else None

    def counted(self, origins: Iterable[tuple[str, str]], side: str, count: int
                ) -> Counter[str]:
        """The places of the doors counted from each of ``origins``, each once."""
        found = (self.door(v, side, count) for _, v in origins)
        return Counter(self.rooms[r] for r in found if r is not None)

    def ends_counted(self, origins: Sequence[frozenset[tuple[str, str]]], side: str,
                     count: int, path: Sequence[str], behaviors: Sequence[str], *,
                     last: bool = False) -> bool:
        """Whether a plan (its node ``path`` and ``behaviors``) passes one of each set of
        ``origins`` (one set a landmark word) and, from one it passes of the word it
        passes last ("past the TV and the sofa"; with ``last``, the last one: "past the
        vases"), follows the corridor to the ``count``-th door on ``side`` and enters it
        there."""
        if not origins or not behaviors or DOOR_SIDES.get(behaviors[-1]) != side:
            return False
        steps = list(zip(path, path[1:], strict=False))
        passed = [sorted(i for i, s in enumerate(steps) if s in of_word) for of_word in origins]
        if not all(passed):
            return False
        starts = max(passed, key=lambda p: p[-1])
        for i in starts[-1:] if last else starts:
            if all(b == "cf" for b in behaviors[i + 1:-1]) and \
                    self.door(path[i + 1], side, count) == path[-1]:
                return True
        return False


def _facing(navmap: NavMap, rooms: dict[str, str]) -> dict[tuple[str, str], str]:
    """For each door (a position and the room it opens into), the position of the same
    corridor with a door into that room on the other side: the nearest, where there are
    several and the map has a layout."""
    nodes = navmap.node_index()
    entries: defaultdict[str, list[tuple[str, str]]] = defaultdict(list)
    for e in navmap.edges:
        if e.behavior in DOOR_SIDES and e.target in rooms and e.source not in rooms:
            entries[e.target].append((e.source, e.behavior))

    def apart(a: str, b: str) -> float:
        na, nb = nodes[a], nodes[b]
        if None in (na.x, na.y, nb.x, nb.y):
            return 0.0
        return float((na.x - nb.x) ** 2 + (na.y - nb.y) ** 2)  # type: ignore[operator]

    out: dict[tuple[str, str], str] = {}
    for room, doors in entries.items():
        for position, side in doors:
            other = [p for p, s in doors if s != side
                     and nodes[p].place_id == nodes[position].place_id]
            if other:
                out[(position, room)] = min(other, key=lambda p: apart(p, position))
    return out


@per_object
def map_corridors(navmap: NavMap) -> Corridors:
    """:class:`Corridors` of ``navmap``: on a place-level map, whose corridor is one node,
    nothing to count along."""
    rooms = {n.id: n.place_id for n in navmap.nodes if n.type in ROOM_TYPES}
    ahead: dict[str, str] = {}
    doors: defaultdict[tuple[str, str], list[str]] = defaultdict(list)
    if navmap.declares_places:
        for e in navmap.edges:
            if e.behavior == "cf" and e.source != e.target:
                ahead.setdefault(e.source, e.target)
            if e.behavior in DOOR_SIDES and e.target in rooms and e.source not in rooms:
                doors[(e.source, DOOR_SIDES[e.behavior])].append(e.target)
    return Corridors(ahead, {k: tuple(v) for k, v in doors.items()}, rooms,
                     _facing(navmap, rooms) if ahead else {})
