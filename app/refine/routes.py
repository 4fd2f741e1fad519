"""What driven routes say about a building, read off their place-level steps.

A route is cut into *runs*: its stays in one corridor, each from an *entry* (a door,
a junction with another corridor, or the route's start) to an *exit*, with the count
of ``cf`` steps between them. Around the runs lie the events that tie them together:
leaving or entering a room by its door, turning from one corridor into another, and
``oio``, which crosses a corridor from one door to the door opposite.

>>> facts = read_routes(["O-1 oor C-1 cf C-1 cf C-1 lt C-2 iol R-1"],
...                     open_places={"C-1", "C-2"})
>>> [(r.corridor, r.entry, r.exit, r.steps) for r in facts.runs]
[('C-1', ('door', 'O-1', 'C-1'), ('junction', 'C-1', 'C-2'), 2), \
('C-2', ('junction', 'C-2', 'C-1'), ('door', 'R-1', 'C-2'), 0)]
>>> [(d.room, d.behavior) for d in facts.doors], facts.turns[0].behavior
([('O-1', 'oor'), ('R-1', 'iol')], 'lt')
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

from app.refine.constraints import Reason
from app.refine.errors import RouteConflict

__all__ = ["Attachment", "DoorUse", "Opposite", "RouteFacts", "Run", "TurnUse", "describe",
           "read_routes"]

# ("door", room, corridor) | ("junction", corridor, other corridor) | ("start"|"end", route, c)
Attachment = tuple[str, str, str]
RunKey = tuple[str, int, int]  # ("run", route, number)

LEAVE = frozenset({"ool", "oor"})
ENTER = frozenset({"iol", "ior"})
CF = "cf"
OIO = "oio"


def describe(att: Attachment) -> str:
    """``the door of O-1``, ``the junction with C-2``, ``the start of routes[3]``."""
    kind, a, b = att
    if kind == "door":
        return f"the door of {a}"
    if kind == "junction":
        return f"the junction with {b}"
    return f"the {kind} of routes[{a}]"


@dataclass(frozen=True)
class Run:
    """A stay in one corridor: ``steps`` cf steps from ``entry`` to ``exit``."""

    route: int
    number: int
    corridor: str
    entry: Attachment
    exit: Attachment
    steps: int

    @property
    def key(self) -> RunKey:
        return ("run", self.route, self.number)

    def reason(self) -> Reason:
        plural = "" if self.steps == 1 else "s"
        return Reason(self.route, f"{self.steps} cf step{plural} along {self.corridor} from "
                      f"{describe(self.entry)} to {describe(self.exit)}")


@dataclass(frozen=True)
class DoorUse:
    """``room`` left (ool/oor) into, or entered (iol/ior) from, the run ``run``."""

    route: int
    run: RunKey
    room: str
    corridor: str
    behavior: str

    def reason(self) -> Reason:
        side = "left" if self.behavior.endswith("l") else "right"
        verb = "leaves" if self.behavior in LEAVE else "enters"
        return Reason(self.route, f"'{self.behavior}' {verb} {self.room} with its door on the "
                      f"robot's {side} in {self.corridor}")


@dataclass(frozen=True)
class TurnUse:
    """A turn (lt, rt, sp, chl, chr, chs) from the run ``before`` into the run ``after``."""

    route: int
    before: RunKey
    after: RunKey
    source: str
    target: str
    behavior: str

    def reason(self) -> Reason:
        return Reason(self.route, f"'{self.behavior}' from {self.source} into {self.target}")


@dataclass(frozen=True)
class Opposite:
    """``oio`` from ``room`` into ``other``: their doors face each other."""

    route: int
    room: str
    other: str

    def reason(self) -> Reason:
        return Reason(self.route, f"'oio' crosses from {self.room} into {self.other}, "
                      "the door opposite")


@dataclass
class RouteFacts:
    runs: list[Run] = field(default_factory=list)
    doors: list[DoorUse] = field(default_factory=list)
    turns: list[TurnUse] = field(default_factory=list)
    opposite: list[Opposite] = field(default_factory=list)
    rooms: dict[str, int] = field(default_factory=dict)  # room -> first route touching it


@dataclass
class _Walk:
    """One route being read: the run in progress, if the robot is in a corridor."""

    route: int
    facts: RouteFacts
    corridor: str | None = None
    entry: Attachment | None = None
    steps: int = 0
    number: int = 0

    def begin(self, corridor: str, entry: Attachment) -> RunKey:
        self.corridor, self.entry, self.steps = corridor, entry, 0
        return ("run", self.route, self.number)

    def finish(self, exit_: Attachment) -> RunKey:
        assert self.corridor is not None and self.entry is not None
        run = Run(self.route, self.number, self.corridor, self.entry, exit_, self.steps)
        self.facts.runs.append(run)
        self.number += 1
        self.corridor = None
        return run.key


def _bad(route: int, step: int, text: str) -> RouteConflict:
    return RouteConflict("a step that no corridor geometry holds",
                         [Reason(route, f"step {step}: {text}")],
                         headline=f"routes[{route}] cannot be refined")


def _step(walk: _Walk, step: int, here: str, behavior: str, there: str,
          open_places: Collection[str]) -> None:
    facts, i = walk.facts, walk.route
    if here not in open_places:
        facts.rooms.setdefault(here, i)
        if behavior in LEAVE:
            run = walk.begin(there, ("door", here, there))
            facts.doors.append(DoorUse(i, run, here, there, behavior))
        elif behavior == OIO:
            facts.opposite.append(Opposite(i, here, there))
            facts.rooms.setdefault(there, i)
        return
    if behavior == CF:
        if there != here:
            raise _bad(i, step, f"'cf' from {here} to {there}: cf stays in its corridor")
        walk.steps += 1
    elif behavior in ENTER:
        run = walk.finish(("door", there, here))
        facts.doors.append(DoorUse(i, run, there, here, behavior))
        facts.rooms.setdefault(there, i)
    else:
        if there == here:
            raise _bad(i, step, f"'{behavior}' from {here} into itself: a turn joins two "
                       "corridors")
        before = walk.finish(("junction", here, there))
        after = walk.begin(there, ("junction", there, here))
        facts.turns.append(TurnUse(i, before, after, here, there, behavior))


def read_routes(plans: Sequence[str], *, open_places: Collection[str]) -> RouteFacts:
    """The runs and events of every plan; ``open_places`` are the corridor (and hall) ids.

    The plans are taken to be valid steps of their map (the validator checks that).
    """
    facts = RouteFacts()
    for i, plan in enumerate(plans):
        tokens = plan.split()
        walk = _Walk(i, facts)
        here = tokens[0]
        if here in open_places:
            walk.begin(here, ("start", str(i), here))
        else:
            facts.rooms.setdefault(here, i)
        for k in range(1, len(tokens) - 1, 2):
            behavior, there = tokens[k], tokens[k + 1]
            _step(walk, (k + 1) // 2, here, behavior, there, open_places)
            here = there
        if walk.corridor is not None:
            walk.finish(("end", str(i), walk.corridor))
    return facts
