"""The corridor geometry that a map's routes describe, solved as constraints.

Each corridor is a straight axis with integer positions; the compass direction in
which its positions grow is its *axis* (0 E, 1 N, 2 W, 3 S, in the map's own frame).
A run heads along the axis (``sign`` 0) or against it (1); a door opens on the left
of the axis (``side`` 0) or on its right (1). Three stages, each a set of
difference constraints:

1. axes: a turn fixes the angle between two corridors (lt and rt a quarter turn, sp
   and chs none); the first corridor of each connected set runs east;
2. signs and sides, modulo 2: ``oor``/``ior`` put a door on the robot's right,
   ``ool``/``iol`` on its left, a turn fixes the signs of the runs on either side of
   it, and ``oio`` puts two doors opposite each other;
3. positions: a run of k cf steps puts its exit k positions from its entry, along
   or against the axis; ``oio`` puts two doors at one position.

Runs that no door ties together may agree in sign or not; where their positions meet
in one corridor, the signs that keep every count consistent are chosen
(:mod:`app.refine.signs`).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

from app.refine.constraints import Contradiction, Potentials
from app.refine.errors import RouteConflict
from app.refine.routes import Attachment, DoorUse, RouteFacts
from app.refine.signs import SignChoice, choose_signs

__all__ = ["FLIP", "MIRROR", "TURN_ANGLE", "Geometry", "solve"]

# Quarter turns to the left that each turn makes; the turn that undoes it, driven back.
TURN_ANGLE = {"lt": 1, "rt": 3, "sp": 0, "chs": 0, "chl": 1, "chr": 3}
MIRROR = {"lt": "rt", "rt": "lt", "sp": "sp", "chs": "chs", "chl": "chr", "chr": "chl"}
# 1 where the door is on the robot's right as it leaves or enters.
FLIP = {"ool": 0, "iol": 0, "oor": 1, "ior": 1}


@dataclass
class Geometry:
    """The solved map: axes, signs of runs, sides of doors and positions of attachments."""

    facts: RouteFacts
    axis: dict[str, int]
    signs: Potentials[tuple[str, object, object]]  # runs and doors, modulo 2
    flipped: dict[object, int]  # sign-component root -> 1 where the choice turned it
    places: Potentials[Attachment]  # attachments, integer positions
    doors: dict[str, Attachment]  # room -> its door
    first_use: dict[Attachment, DoorUse]

    def sign(self, key: tuple[str, object, object]) -> int:
        """0 along its corridor's axis, 1 against it (a run); 0 left, 1 right (a door)."""
        root, value = self.signs.find(key)
        return (value + self.flipped.get(root, 0)) % 2

    def group(self, att: Attachment) -> Attachment:
        return self.places.find(att)[0]

    def position(self, att: Attachment) -> int:
        """Position on the axis, relative to the first attachment of its group."""
        return self.places.find(att)[1]


def _axes(facts: RouteFacts, corridors: Collection[str]) -> dict[str, int]:
    parity: Potentials[str] = Potentials(2)
    for t in facts.turns:
        try:
            parity.add(t.source, t.target, TURN_ANGLE[t.behavior], t.reason())
        except Contradiction as err:
            raise RouteConflict("the turns disagree on which corridors meet square and which "
                                "in line", err.reasons) from None
    frame: Potentials[str] = Potentials(4)
    for c in sorted(corridors):
        frame.touch(c)
    for t in facts.turns:
        if not frame.same(t.source, t.target):
            frame.add(t.source, t.target, TURN_ANGLE[t.behavior], t.reason())
    axis: dict[str, int] = {}
    for members in frame.components(sorted(corridors)).values():
        for c in members:
            axis[c] = frame.difference(members[0], c) or 0
    return axis


def _doors(facts: RouteFacts) -> tuple[dict[str, Attachment], dict[Attachment, DoorUse]]:
    """Each room's one door, from the routes that use it or, for a room only ever
    reached by ``oio``, from the door it faces."""
    doors: dict[str, Attachment] = {}
    first: dict[Attachment, DoorUse] = {}
    for use in facts.doors:
        att: Attachment = ("door", use.room, use.corridor)
        first.setdefault(att, use)
        held = doors.setdefault(use.room, att)
        if held != att:
            raise RouteConflict(f"{use.room} has doors on {held[2]} and {use.corridor}; a "
                                "refined room has one door", [first[held].reason(),
                                                              use.reason()])
    changed = True
    while changed:
        changed = False
        for o in facts.opposite:
            for room, other in ((o.room, o.other), (o.other, o.room)):
                if room not in doors and other in doors:
                    doors[room] = ("door", room, doors[other][2])
                    changed = True
    return doors, first


def _signs(facts: RouteFacts, axis: dict[str, int], doors: dict[str, Attachment],
           first: dict[Attachment, DoorUse]) -> Potentials[tuple[str, object, object]]:
    signs: Potentials[tuple[str, object, object]] = Potentials(2)
    try:
        for use in facts.doors:
            signs.add(use.run, ("door", use.room, use.corridor), FLIP[use.behavior],
                      use.reason())
        for t in facts.turns:
            turn = (axis[t.source] - axis[t.target] + TURN_ANGLE[t.behavior]) % 4
            signs.add(t.before, t.after, turn // 2, t.reason())
        for o in facts.opposite:
            a, b = doors.get(o.room), doors.get(o.other)
            if a is None or b is None:
                continue
            if a[2] != b[2]:
                uses = [first[d].reason() for d in (a, b) if d in first]
                raise RouteConflict(f"'oio' joins {o.room} and {o.other}, whose doors open on "
                                    f"{a[2]} and {b[2]}", [*uses, o.reason()])
            signs.add(a, b, 1, o.reason())
    except Contradiction as err:
        raise RouteConflict("no choice of the way each run heads and the side each door "
                            "opens on fits them all", err.reasons) from None
    return signs


def _position_edges(facts: RouteFacts, signs: Potentials[tuple[str, object, object]],
                    doors: dict[str, Attachment]) -> list[SignChoice]:
    edges = []
    for run in facts.runs:
        root, value = signs.find(run.key)
        edges.append(SignChoice(run.entry, run.exit, run.steps * (1 - 2 * value), root,
                                run.reason()))
    for o in facts.opposite:
        a, b = doors.get(o.room), doors.get(o.other)
        if a is not None and b is not None:
            edges.append(SignChoice(a, b, 0, None, o.reason()))
    return edges


def solve(facts: RouteFacts, corridors: Collection[str]) -> Geometry:
    """The geometry of every corridor the routes use; :class:`RouteConflict` if none fits."""
    axis = _axes(facts, corridors)
    doors, first = _doors(facts)
    signs = _signs(facts, axis, doors, first)
    edges = _position_edges(facts, signs, doors)
    flipped, places = choose_signs(edges)
    for att in doors.values():
        places.touch(att)
        signs.touch(att)
    return Geometry(facts, axis, signs, flipped, places, doors, first)
