"""Rooms an instruction names, and plans held to them.

People often name where they want to go ("... and enter office 11 on your right"), and
on a detour the rooms they want to stop at on the way ("stop at room 0 first, then ...").
A model that reads the words may still end in the door before it, or skip the stop. With
*named goals*, a plan is held to the rooms the instruction names by type and number (or
by type alone, where the map has one room of the type: "the kitchen"):

* its goal is the room the last sentence names (:func:`named_goal`), or one of the rooms
  of the type it names where the map has several ("the bathroom": :func:`named_type`);
* it enters or leaves the rooms the instruction names on the way, in the order named,
  leaving out those it names as passed ("walk past office 5", "across from room 2")
  (:func:`named_visits`).

A plan that misses either gives way to the likeliest plan of a beam that meets both, or
failing that to the likeliest that ends in the named goal; when no plan of the beam
does, the model's plan stands. The route stays the model's: a beam plan is held to
names, never built from them.

>>> named_room("pass office 1 and go into room 1", {"O-1", "R-1"})
'R-1'
>>> named_room("go into room 1, not room 7", {"R-1"})  # room 7 is not on the map
'R-1'
>>> named_goal("Leave Office-2. Then enter the kitchen.", {"O-2", "K-0"})  # its one kitchen
'K-0'
>>> named_goal("Leave Office-2. Then enter a room.", {"O-2", "R-0"})  # names no room
>>> named_goal("Leave the lab. Office-5 is the second door on the left.", {"O-5"})
'O-5'
"""

from __future__ import annotations

import re
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass, replace

from app.maps.schema import NavMap
from app.translator.plans import PlanJob, PlanResult

__all__ = ["FINE_RERANK_BEAMS", "RERANK_BEAMS", "Named", "honour_named_goals", "last_sentence",
           "mentions", "named_goal", "named_room", "named_type", "named_visits",
           "rerank_beams", "resolve", "visits_in_order"]

PREFIX = {"office": "O", "room": "R", "kitchen": "K", "bathroom": "B", "restroom": "B",
          "lab": "L"}
NAMED = re.compile(r"\b(office|room|kitchen|bathroom|restroom|lab)s?"
                   r"(?:\s*-?\s*(?:number\s*)?(\d+))?\b", re.IGNORECASE)
BY_TYPE = ("kitchen", "bathroom", "restroom", "lab")  # a name of these without a number is
# a room where the map has one of its type ("the kitchen"); "the room", "an office" are not
TYPE_PREFIXES = frozenset(PREFIX[k] for k in BY_TYPE)
TYPE_NAMES = {p: next(k for k in BY_TYPE if PREFIX[k] == p) for p in TYPE_PREFIXES}  # "B":
# "bathroom", as a plan's note says it
PASSING = re.compile(r"\b(?:past|pass|passes|passed|passing|opposite|beyond|beside|by"
                     r"|across\s+from|next\s+to)\b")
LEAVING = re.compile(r"\b(?:exit|exits|exiting|leave|leaves|leaving|out\s+of|from)\b")
ENTERING = re.compile(r"\b(?:into|enter|in|to|at|reach)\s*$")
LIST_GAP = re.compile(r"^[\s,]*(?:(?:and|or)\s+)?(?:the\s+)?$")  # "office 2, office 9 and"
SENTENCE_END = re.compile(r"[.!?;]+(?:\s+|$)")
RERANK_BEAMS = (4, 16)  # the beams a plan that misses the names is searched again with
FINE_RERANK_BEAMS = (4, 8)  # on a fine-grained map: dev and held-out maps score as high or
# higher with 8 than with 16 (benchmarks/named_goals.py), at half the widest search's cost


def _names(text: str) -> Iterator[re.Match[str]]:
    """The names in ``text`` that can be a room: with a number, or a type of
    :data:`BY_TYPE` alone ("the room", "an office" are not)."""
    return (m for m in NAMED.finditer(text) if m.group(2) or m.group(1).lower() in BY_TYPE)


def mentions(text: str) -> list[tuple[str, str]]:
    """Each room ``text`` names, in order, as (room, how). The room is a node id for a
    name with a number ("office 5", "Room-8" give ``O-5``, ``R-8``), else the prefix of
    its type for a kitchen, bathroom or lab named alone ("the kitchen" gives ``K``), which
    :func:`resolve` finds on a map. How: ``"passed"`` after a passing word ("walk past",
    "across from", among the three words before the name, and the rest of a list that
    follows one), ``"left"`` after a word of leaving ("exit", "out of", "from"), else
    ``"entered"``; a name just after "into", "enter", "to", "at", "in" or "reach" is
    always entered.

    >>> mentions("Exit office 1, walk past office 2, room 3 and go into Room-1")
    [('O-1', 'left'), ('O-2', 'passed'), ('R-3', 'passed'), ('R-1', 'entered')]
    >>> mentions("go straight across into lab 3, then leave the kitchen for an office")
    [('L-3', 'entered'), ('K', 'left')]
    """
    out: list[tuple[str, str]] = []
    how, end, low = "entered", 0, text.lower()
    for m in _names(text):
        kind, number = m.group(1).lower(), m.group(2)
        gap = low[end:m.start()]
        window = " ".join(gap.split()[-3:])
        if ENTERING.search(window):
            how = "entered"
        elif PASSING.search(window):
            how = "passed"
        elif LEAVING.search(window):
            how = "left"
        elif not (how == "passed" and LIST_GAP.match(gap)):
            how = "entered"
        end = m.end()
        out.append((PREFIX[kind] + (f"-{int(number)}" if number is not None else ""), how))
    return out


def resolve(room: str, nodes: Collection[str]) -> str | None:
    """The node of ``nodes`` that a room of :func:`mentions` is: the id itself if the map
    has it, for a type alone the one room of that type the map has, else None.

    >>> resolve("K", {"K-1", "O-1"}), resolve("O", {"O-1"}), resolve("B", {"B-1", "B-2"})
    ('K-1', None, None)
    """
    if "-" in room:
        return room if room in nodes else None
    of_type = _of_type(room, nodes)
    return of_type[0] if len(of_type) == 1 else None


def _of_type(prefix: str, nodes: Collection[str]) -> list[str]:
    """The rooms of ``nodes`` of the type a prefix of :data:`TYPE_PREFIXES` names."""
    return [n for n in nodes if n.startswith(prefix + "-")] if prefix in TYPE_PREFIXES else []


def named_room(text: str, nodes: Collection[str]) -> str | None:
    """The last room ``text`` names as entered (:func:`mentions`) that ``nodes`` holds; a
    name by number the map lacks is skipped, but a type the map has several rooms of
    ("the bathroom") leaves the room unknown (None).

    >>> named_room("go into the kitchen, then the bathroom", {"K-1", "B-1", "B-2"})
    """
    hit = _goal_mention(text, nodes)
    return hit[1] if hit is not None else None


def named_type(text: str, nodes: Collection[str]) -> str | None:
    """The type prefix of the last room ``text`` names as entered, where that is a type
    alone the map has several rooms of: a plan can still be held to end in one of them.

    >>> named_type("go into the kitchen, then the bathroom", {"K-1", "B-1", "B-2"})
    'B'
    >>> named_type("go into the bathroom", {"B-1"}) is None  # one: named_room's
    True
    """
    hit = _goal_mention(text, nodes)
    return hit[0] if hit is not None and hit[1] is None else None


def _goal_mention(text: str, nodes: Collection[str]) -> tuple[str, str | None] | None:
    """The last room ``text`` names as entered that the map holds, as (the mention, its
    node); the node is None for a type the map has several rooms of."""
    for room, how in reversed(mentions(text)):
        if how != "entered":
            continue
        node = resolve(room, nodes)
        if node is not None:
            return room, node
        if "-" not in room and _of_type(room, nodes):  # several rooms of the type
            return room, None
    return None


def named_visits(text: str, nodes: Collection[str]) -> list[str]:
    """The rooms ``text`` names as entered or left (not passed, :func:`mentions`) that
    ``nodes`` holds, in the order named, a room named twice in a row once.

    >>> named_visits("Exit office 1, walk past office 2, room 3 and go into room 1. "
    ...              "Leave room 1 and enter office 9", {"O-1", "O-2", "R-1", "R-3"})
    ['O-1', 'R-1']
    """
    out: list[str] = []
    for room, how in mentions(text):
        node = resolve(room, nodes) if how != "passed" else None
        if node is not None and (not out or out[-1] != node):
            out.append(node)
    return out


def visits_in_order(visits: Sequence[str], path: Sequence[str]) -> bool:
    """Whether ``path`` holds ``visits`` in their order (others may come between).

    >>> visits_in_order(["O-1", "R-1"], ["O-1", "C-0", "R-1"]), visits_in_order(
    ...     ["R-1", "O-1"], ["O-1", "C-0", "R-1"])
    (True, False)
    """
    rest = iter(path)
    return all(any(n == v for n in rest) for v in visits)


def sentences(text: str) -> list[str]:
    """The non-empty sentences of ``text`` (split at ``.``, ``!``, ``?`` and ``;``).

    >>> sentences('"Exit the room. Enter office 3 on the left."')
    ['Exit the room', 'Enter office 3 on the left']
    """
    return [p for p in (p.strip() for p in SENTENCE_END.split(text.strip().strip('"'))) if p]


def last_sentence(text: str) -> str:
    """The last non-empty sentence of ``text`` (:func:`sentences`), or ``""``."""
    parts = sentences(text)
    return parts[-1] if parts else ""


def named_goal(instruction: str, nodes: Collection[str]) -> str | None:
    """The room the instruction's last sentence names that the map holds, or None."""
    return named_room(last_sentence(instruction), nodes)


@dataclass(frozen=True)
class Named:
    """What an instruction names that a plan is held to: the goal its last sentence names
    (or None), else the type of room it names there where the map has several (``kind``,
    a prefix: ``"B"``), and the rooms it names on the way, in order."""

    goal: str | None
    visits: tuple[str, ...] = ()
    kind: str | None = None

    @classmethod
    def of(cls, job: PlanJob) -> Named | None:
        """What ``job``'s instruction names on its map, or None when it names nothing."""
        if next(_names(job.instruction), None) is None:  # most: no node ids to build
            return None
        nodes = {n.id for n in job.map.nodes}
        room, node = _goal_mention(last_sentence(job.instruction), nodes) or (None, None)
        named = cls(node, tuple(named_visits(job.instruction, nodes)),
                    room if node is None else None)
        return named if named.goal is not None or named.kind or named.visits else None

    def ends_as_named(self, plan: PlanResult) -> bool:
        """Whether ``plan`` ends in the named goal, or in a room of the named type."""
        if self.goal is not None:
            return plan.goal == self.goal
        return self.kind is None or plan.goal.startswith(self.kind + "-")

    def met_by(self, plan: PlanResult) -> bool:
        return self.ends_as_named(plan) and visits_in_order(self.visits, plan.path)

    def note(self, was: PlanResult) -> str:
        """The warning of a plan held to these names in place of ``was``."""
        held = []
        via = [v for v in self.visits if v not in (was.path[0], self.goal)]
        if via and not visits_in_order(self.visits, was.path):
            held.append(f"goes by way of {', '.join(via)}, as the instruction names")
        if not self.ends_as_named(was):
            room = self.goal or f"a {TYPE_NAMES[self.kind or '']}"
            held.append(f"ends in {room}, the room the instruction's last sentence names")
        return "; ".join([*held, f"the model's likeliest plan ended in {was.goal}"])


def _held(named: Named, candidates: Sequence[PlanResult]) -> tuple[Named, PlanResult] | None:
    """The likeliest candidate that meets ``named``, else the likeliest that ends as it
    names (with the names it was held to), else None."""
    for held in (named, Named(named.goal, kind=named.kind)):
        if held.goal is None and held.kind is None and not held.visits:
            return None
        best = next((c for c in candidates if held.met_by(c)), None)
        if best is not None:
            return held, best
    return None


def rerank_beams(navmap: NavMap) -> tuple[int, ...]:
    """The beams :func:`honour_named_goals` tries on ``navmap``: :data:`FINE_RERANK_BEAMS`
    on a fine-grained map (its nodes name their places), else :data:`RERANK_BEAMS`."""
    return FINE_RERANK_BEAMS if navmap.declares_places else RERANK_BEAMS


def honour_named_goals(requests: Sequence[PlanJob], results: list[PlanResult],
                       replan: Callable[[list[PlanJob]], list[PlanResult]]
                       ) -> list[PlanResult]:
    """``results`` with each plan that misses what its instruction names (:class:`Named`)
    replaced by the likeliest beam plan that meets it. The beams of :func:`rerank_beams`
    are tried in turn, each only for the plans the narrower one could not hold to all
    the names: a request of a narrower beam is planned again by ``replan`` with it (and
    still answers as many plans as it asked for); a wider beam's own alternatives are
    searched."""
    pending = {i: named for i, (job, res) in enumerate(zip(requests, results, strict=True))
               if (named := Named.of(job)) is not None and not named.met_by(res)}
    found: dict[int, tuple[Named, PlanResult, PlanResult]] = {}  # held, plan, its beam
    beams = {i: rerank_beams(requests[i].map) for i in pending}
    for stage in range(max(map(len, beams.values()), default=0)):
        width = {i: beams[i][stage] for i in pending if stage < len(beams[i])}
        narrow = [i for i in width if requests[i].beam_size < width[i]]
        wider = dict(zip(narrow, replan([replace(requests[i], beam_size=width[i])
                                         for i in narrow]) if narrow else [], strict=True))
        for i, named in list(pending.items()):
            if i not in width:
                continue
            source = wider.get(i, results[i])
            hit = _held(named, (source, *source.alternatives))
            if hit is not None and (i not in found or hit[0] == named):
                found[i] = (hit[0], hit[1], source)
            if hit is not None and hit[0] == named:
                del pending[i]
    out = list(results)
    for i, named in pending.items():
        if i not in found and (named.goal or named.kind):  # no plan of any beam ends there
            room = named.goal or f"a {TYPE_NAMES[named.kind or '']}"
            out[i] = replace(results[i], warnings=[
                *results[i].warnings,
                f"the instruction's last sentence names {room}, but no plan of a beam of "
                f"{max(beams[i])} ends there: this plan, the model's likeliest, ends in "
                f"{results[i].goal}"])
    for i, (held, best, source) in found.items():
        if held.met_by(results[i]):  # the model's plan already meets what could be held
            continue
        others = [c for c in (results[i], *results[i].alternatives) if c is not best]
        out[i] = replace(best, warnings=[*source.warnings, held.note(results[i])],
                         alternatives=others[: len(results[i].alternatives)]
                         if requests[i].beam_size > 1 else [], held=("named_goals",))
    return out
