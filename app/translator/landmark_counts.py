"""Doors counted from a landmark: "take the second door on your right after the printer".

On a fine-grained map a corridor is a line of positions, so a door that an instruction
counts from a landmark can be found: walk on from where the landmark is passed and count
the doors on the side named, or, for a door counted before it, count back from it.
:func:`door_count` reads the count from the last sentence.
:func:`map_corridors` gathers how the doors follow one another along each corridor, and
:meth:`Corridors.steps_past` the steps that pass a mark, where a count starts:

- a mark on an edge between two corridor positions is passed by that step, and a door
  at its far end is after the landmark;
- a mark on a door (the edge into or out of a room) is passed by the step that walks on
  from that door, in either heading, so that door itself is not counted.

>>> door_count("Walk past the vase and take the second door on your right")
(2, 'right', False)
>>> door_count("Enter the next room before the printer")
(1, None, True)
>>> door_count("Walk past the shoes, turn left at the end, and take the first door") is None
True
>>> door_count("Take the second door on your right") is None  # counted from no landmark
True
>>> door_count("After the tv, take the second right"), door_count("Pass the tv, take the "
...     "first left and then the door on your right")
((2, 'right', False), None)
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from app.maps.fingerprints import per_object
from app.maps.schema import ROOM_TYPES, NavMap

__all__ = ["AFTER_WORDS", "COUNTED_SIDE", "DOOR_SIDES", "LAST", "ORDINALS", "ORDINAL_NAMES",
           "OTHER_SIDE", "SIDE_AFTER", "Corridors", "Origin", "Passing", "door_count",
           "map_corridors"]

LAST = -1  # the count of "the last door": the last on its side before the corridor ends
ORDINALS = {"first": 1, "next": 1, "1st": 1, "second": 2, "2nd": 2, "third": 3, "3rd": 3,
            "fourth": 4, "4th": 4, "fifth": 5, "5th": 5, "last": LAST}
ORDINAL_NAMES = {1: "first", 2: "second", 3: "third", 4: "fourth", 5: "fifth", LAST: "last"}
COUNTED = re.compile(r"\b(" + "|".join(ORDINALS)
                     + r")\s+(?:door|doorway|entrance|opening|room|one)s?\b", re.IGNORECASE)
# "take the second left after the vase": a door, unless a hall or a turn is named
OPEN_WORDS = r"(?:turn|hall|hallway|corridor|intersection|junction)s?"
COUNTED_SIDE = re.compile(r"\b(" + "|".join(ORDINALS) + r")\s+(left|right)\b(?!-?\s*"
                          r"(?:hand\s+)?" + OPEN_WORDS + r"\b)", re.IGNORECASE)
LATER = re.compile(r"\b(?:left|right|then|turn(?:s|ed|ing)?|" + OPEN_WORDS + r")\b",
                   re.IGNORECASE)
SIDE_AFTER = re.compile(r"\s+(?:on|to)\s+(?:your|the)\s+(left|right)\b", re.IGNORECASE)
# "the door on your left just past the printer": the first door on that side past it
JUST = re.compile(r"\b(?:door|doorway|entrance|opening|room|one)s?\b(?P<side>" + SIDE_AFTER.pattern
                  + r")?\s+(?:just|immediately)\s+(?P<order>before|after|past|beyond)\b",
                  re.IGNORECASE)
AFTER_WORDS = ("after", "past", "beyond", "pass", "passes", "passed", "passing")
ORDER = re.compile(r"\b(before|" + "|".join(AFTER_WORDS) + r")\b", re.IGNORECASE)
TURN = re.compile(r"\b(turn(?:s|ed|ing)?|corner|end of)\b", re.IGNORECASE)
DOOR_SIDES = {"iol": "left", "ior": "right"}
OTHER_SIDE = {"left": "right", "right": "left"}


def door_count(sentence: str) -> tuple[int, str | None, bool] | None:
    """The ordinal of the door ``sentence`` counts from a landmark ("the second door"),
    the side said right after it ("on your left"), and whether the door is counted before
    the landmark ("the second door on your left before the printer"; else after it, as
    past, beyond and passing say), by the order word that follows the ordinal, or else the
    last one before it. "The second left" counts doors on the left, where no hall or turn
    is named with it and no side, turn, hall or "then" follows it; the door "just" (or
    "immediately") past or before a landmark is the first so counted. None where it names
    no ordinal door or no order, or turns after saying after (the count would start round
    a corner).

    >>> door_count("take the door on your left just before the printer")
    (1, 'left', True)
    """
    counted, said = COUNTED.search(sentence), None
    just = JUST.search(sentence) if counted is None else None
    if just is not None:  # "the door just past the vase": the first one past it
        side = SIDE_AFTER.match(just["side"] or "")
        return 1, side.group(1).lower() if side else None, just["order"].lower() == "before"
    if counted is None:  # "the first right": the door, where nothing follows it
        counted = COUNTED_SIDE.search(sentence)
        if counted is None or LATER.search(sentence, counted.end()):
            return None
        said = counted.group(2).lower()
    follows = ORDER.search(sentence, counted.end())
    precedes = [m for m in ORDER.finditer(sentence) if m.end() <= counted.start()]
    order = follows or (precedes[-1] if precedes else None)
    if order is None:
        return None
    before = order.group(1).lower() == "before"
    if not before and TURN.search(sentence, order.end(),
                                  len(sentence) if follows else counted.start()):
        return None
    side = SIDE_AFTER.match(sentence, counted.end())
    return (ORDINALS[counted.group(1).lower()], said or (side.group(1).lower() if side
                                                           else None), before)


Origin = tuple[str, str, bool]  # a step that passes a mark, and whether the mark is on a door
Passing = tuple[str, str, str, bool]  # the same with the side the landmark is seen on


@dataclass(frozen=True)
class Corridors:
    """One map's corridors for counting doors: ``ahead`` the position a ``cf`` step leads
    to and ``behind`` the one it comes from, ``doors`` the rooms whose doors open on each
    side of a position, ``rooms`` their places, and ``facing`` each door's position facing
    the other way."""

    ahead: dict[str, str]
    behind: dict[str, str]
    doors: dict[tuple[str, str], tuple[str, ...]]  # (position, side) -> rooms
    rooms: dict[str, str]  # room node -> its place
    facing: dict[tuple[str, str], str]  # (position, room) -> the position facing back

    def steps_past(self, source: str, target: str, side: str) -> list[Passing]:
        """The steps that pass a landmark on ``side`` of the edge ``source`` -> ``target``,
        each with the side a robot taking it sees the landmark on and whether the mark is
        on a door: that edge, between two corridor positions; on a door, the steps that
        walk on from it in either heading (facing back, the landmark is on the other
        side); none on a place-level map, where no edge is between positions."""
        if source not in self.rooms and target not in self.rooms:
            return [(source, target, side, False)] if self.ahead else []
        room, position = (target, source) if target in self.rooms else (source, target)
        if position in self.rooms:
            return []
        back = self.facing.get((position, room))
        both = [(position, side), *([(back, OTHER_SIDE[side])] if back is not None else [])]
        return [(p, self.ahead[p], on, True) for p, on in both if p in self.ahead]

    def at(self, position: str, side: str | None) -> tuple[str, ...]:
        """The rooms whose doors open at ``position`` on ``side`` (None: on either, the
        left first)."""
        if side is not None:
            return self.doors.get((position, side), ())
        return self.doors.get((position, "left"), ()) + self.doors.get((position, "right"), ())

    def door(self, start: str | None, side: str | None, count: int, *, back: bool = False
             ) -> tuple[tuple[str, str], ...]:
        """The position and room of the ``count``-th door on ``side`` (None: on either)
        from position ``start`` on (``start`` included), walking ``cf`` steps (``back``:
        the other way, towards the landmark from where the robot comes), or of the last
        one where ``count`` is :data:`LAST`; none where the corridor ends first. Doors at
        one position are passed at once, so a count that lands among them names each of
        them: facing doors, where no side is said."""
        here, step = start, self.behind if back else self.ahead
        seen: set[str] = set()
        last: tuple[tuple[str, str], ...] = ()
        while here is not None and here not in seen:
            seen.add(here)
            rooms = self.at(here, side)
            if 0 < count <= len(rooms):
                return tuple((here, r) for r in rooms)
            count -= len(rooms) if count > 0 else 0
            last = tuple((here, r) for r in rooms) or last
            here = step.get(here)
        return last if count == LAST else ()

    def counted_door(self, origin: Origin, side: str | None, count: int, before: bool
                     ) -> tuple[tuple[str, str], ...]:
        """The doors counted from ``origin`` (:meth:`door`): after it, from its step's
        target on; before it, back from its source (from the position behind a door's,
        which is not counted), the nearest where the count is :data:`LAST` ("the last
        door before")."""
        source, target, at_door = origin
        if not before:
            return self.door(target, side, count)
        start = self.behind.get(source) if at_door else source
        return self.door(start, side, 1 if count == LAST else count, back=True)

    def between(self, first: Iterable[Origin], second: Iterable[Origin],
                sides: Sequence[str]) -> Counter[str]:
        """The places of the doors on ``sides`` between a mark of one landmark and the
        nearest mark of the other ahead of it, each once a pair: walking on from a mark of
        ``first`` (a step's far end, or past a door) up to a mark of ``second`` (a step's
        near end, or short of a door); none where another mark of ``first`` comes first,
        which is nearer."""
        ends: dict[str, bool] = {}  # a mark's position (or its step's start): on a door?
        for u, _, at_door in second:
            ends[u] = ends.get(u, False) or at_door
        starts = {u for u, _, _ in first}
        out: Counter[str] = Counter()
        for origin in first:
            here: str | None = origin[1]
            seen: list[str] = []
            while here is not None and here not in seen:
                if here in ends:
                    seen += [] if ends[here] else [here]
                    out.update(self.rooms[r] for p in seen for s in sides
                               for r in self.doors.get((p, s), ()))
                    break
                if here in starts:
                    break
                seen.append(here)
                here = self.ahead.get(here)
        return out

    def counted(self, origins: Iterable[Origin], side: str | None, count: int,
                before: bool = False) -> Counter[str]:
        """The places of the doors counted from each of ``origins``, each once an origin."""
        return Counter(self.rooms[room] for o in origins
                       for _, room in self.counted_door(o, side, count, before))

    def ends_counted(self, origins: Sequence[frozenset[Origin]], side: str | None, count: int,
                     path: Sequence[str], behaviors: Sequence[str], *, last: bool = False,
                     before: bool = False) -> bool:
        """Whether a plan (its node ``path`` and ``behaviors``) ends in the ``count``-th
        door on ``side`` counted from a landmark, one set of ``origins`` a landmark word.
        After: it passes a mark of each word and, from one of the word it passes last
        ("past the TV and the sofa"; with ``last``, the last one: "past the vases"),
        follows the corridor to that door and enters it. Before: it passes none, and
        enters the door counted back from one of them. With no ``side``, doors on either
        side count."""
        entered = DOOR_SIDES.get(behaviors[-1]) if behaviors else None
        if not origins or entered is None or side not in (None, entered):
            return False
        steps = list(zip(path, path[1:], strict=False))
        pairs = [{o[:2] for o in of_word} for of_word in origins]
        passed = [sorted(i for i, s in enumerate(steps) if s in of_word) for of_word in pairs]
        if before:
            return not any(passed) and any(
                (path[-2], path[-1]) in self.counted_door(o, side, count, True)
                for of_word in origins for o in of_word)
        if not all(passed):
            return False
        starts = max(passed, key=lambda p: p[-1])
        for i in starts[-1:] if last else starts:
            if all(b == "cf" for b in behaviors[i + 1:-1]) and \
                    (path[-2], path[-1]) in self.door(path[i + 1], side, count):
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
    behind: dict[str, str] = {}
    doors: defaultdict[tuple[str, str], list[str]] = defaultdict(list)
    if navmap.declares_places:
        for e in navmap.edges:
            if e.behavior == "cf" and e.source != e.target:
                ahead.setdefault(e.source, e.target)
                behind.setdefault(e.target, e.source)
            if e.behavior in DOOR_SIDES and e.target in rooms and e.source not in rooms:
                doors[(e.source, DOOR_SIDES[e.behavior])].append(e.target)
    return Corridors(ahead, behind, {k: tuple(v) for k, v in doors.items()}, rooms,
                     _facing(navmap, rooms) if ahead else {})
