"""The landmarks a map marks on its edges: the rooms by each one, and whether a plan passes it.

A map may carry landmarks on its edges (``{"type": "printer", "side": "right"}``); the
models never saw one in training, since the dataset's maps carry none. What a map marks
still says where a door lies that an instruction finds by a landmark ("the door on your
left just before the printer"). :func:`map_marks` gathers, by landmark word, the rooms by
each mark: the room an edge with it enters or leaves (``at``) and, on a fine-grained map,
the rooms whose doors open at either end of a corridor edge that passes it (``along``).
:func:`reading` takes from the last sentence the side the door is on and whether it lies
before or after the landmark; :meth:`Marks.weighing` counts only the marks a plan agrees
with: it enters on the side named, and it passes the landmark's corridor edge when the
door lies after it, and does not when it lies before.

>>> reading("Walk on. Take the door on your left just past the printer.")
Reading(side='left', order='after')
>>> reading("Stop at the door before the vase, on the left or the right")
Reading(side=None, order='before')
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from app.maps.fingerprints import per_object
from app.maps.schema import ROOM_TYPES, NavMap
from app.translator.goals import last_sentence
from app.translator.plans import PlanResult

__all__ = ["ENTERS", "Marks", "Reading", "landmark_key", "map_marks", "reading", "summed"]

SIDE = re.compile(r"\b(left|right)\b", re.IGNORECASE)
ORDER = re.compile(r"\b(before|after|past|beyond|pass(?:es|ed|ing)?)\b", re.IGNORECASE)
AFTER = frozenset({"after", "past", "beyond", "pass", "passes", "passed", "passing"})
ENTERS = {"iol": "left", "ior": "right"}  # the side a plan that ends so enters its goal on


def landmark_key(text: str) -> str:
    """A landmark word or type as the landmark goals key it: lower case, singular, no
    dots ("T.V.s" is "tv")."""
    return text.lower().replace(".", "").removesuffix("s")


def summed(by_word: Mapping[str, Mapping[str, int]], words: Iterable[str]) -> Counter[str]:
    """The place counts of ``words`` in ``by_word`` (word -> place -> count), added up."""
    return sum((Counter(by_word[w]) for w in words if w in by_word), Counter())


@dataclass(frozen=True)
class Reading:
    """Where the last sentence puts the door: on one side, before or after the landmark."""

    side: str | None
    order: str | None  # "before" or "after"


def _one(found: Iterable[str]) -> str | None:
    values = set(found)
    return values.pop() if len(values) == 1 else None


def reading(text: str) -> Reading:
    """The one side (left or right) and the one order (before or after: past, beyond and
    passing are after) the last sentence of ``text`` names; None where it names none or
    both."""
    sentence = last_sentence(text)
    return Reading(_one(m.group(0).lower() for m in SIDE.finditer(sentence)),
                   _one("after" if m.group(0).lower() in AFTER else "before"
                        for m in ORDER.finditer(sentence)))


@dataclass(frozen=True)
class Marks:
    """One map's marks by landmark word: ``at`` the rooms an edge with one enters or
    leaves, ``along`` the rooms whose doors open at either end of a corridor edge with one
    (fine-grained maps), and ``passed`` those corridor edges as (source, target)."""

    at: dict[str, Counter[str]]
    along: dict[str, Counter[str]]
    passed: dict[str, frozenset[tuple[str, str]]]

    def votes(self, words: Iterable[str]) -> Counter[str]:
        """The places the marks of ``words`` are by, each once a mark."""
        words = list(words)
        return summed(self.at, words) + summed(self.along, words)

    def weighing(self, words: frozenset[str], said: Reading, plan: PlanResult,
                 place: str) -> int:
        """How many of the marks by ``place`` weigh ``plan``, which ends there: none if it
        enters on the other side than the one said; of those along a corridor, none if
        it passes no such edge and the door is said to lie after the landmark, or passes
        one and the door is said to lie before it."""
        entered = ENTERS.get(plan.behaviors[-1]) if plan.behaviors else None
        if said.side is not None and entered is not None and entered != said.side:
            return 0
        at = sum(self.at[w][place] for w in words if w in self.at)
        along = sum(self.along[w][place] for w in words if w in self.along)
        if along and said.order is not None:
            steps = set(zip(plan.path, plan.path[1:], strict=False))
            passes = any(steps & self.passed[w] for w in words if w in self.passed)
            if passes != (said.order == "after"):
                along = 0
        return at + along


@per_object
def map_marks(navmap: NavMap) -> Marks:
    """The marks ``navmap`` carries on its edges, by landmark word (:class:`Marks`). On a
    place-level map a corridor is one node, so its edges' marks say no door."""
    rooms = {n.id: n.place_id for n in navmap.nodes if n.type in ROOM_TYPES}
    doors: defaultdict[str, set[str]] = defaultdict(set)  # position -> rooms opening there
    for e in navmap.edges:
        for here, there in ((e.source, e.target), (e.target, e.source)):
            if there in rooms and here not in rooms:
                doors[here].add(rooms[there])
    at: defaultdict[str, Counter[str]] = defaultdict(Counter)
    along: defaultdict[str, Counter[str]] = defaultdict(Counter)
    passed: defaultdict[str, set[tuple[str, str]]] = defaultdict(set)
    for e in navmap.edges:
        by = {rooms[n] for n in (e.source, e.target) if n in rooms}
        corridor = not by and navmap.declares_places
        near = doors[e.source] | doors[e.target] if corridor else by
        for landmark in e.landmarks:
            word = landmark_key(landmark.type)
            if corridor:  # passed, whether or not a door opens by it
                passed[word].add((e.source, e.target))
            if near:
                (along if corridor else at)[word].update(near)
    return Marks(dict(at), dict(along), {w: frozenset(s) for w, s in passed.items()})
