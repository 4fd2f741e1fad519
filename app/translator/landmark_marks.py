"""The landmarks a map marks on its edges: the rooms by each one, and whether a plan passes it.

A map may carry landmarks on its edges (``{"type": "printer", "side": "right"}``); the
models never saw one in training, since the dataset's maps carry none. What a map marks
still says where a door lies that an instruction finds by a landmark ("the door on your
left just before the printer"). :func:`map_marks` gathers, by landmark word, the rooms by
each mark: the room an edge with it enters or leaves (``at``) and, on a fine-grained map,
the rooms whose doors open at either end of a corridor edge that passes it (``along``).
:func:`reading` takes from the last sentence (with the one before it, where only that one
names the landmark: :func:`passage`) the side the door is on and whether it lies before or
after the landmark; :meth:`Marks.weighing` counts only the marks a plan agrees
with: it enters on the side named, and it passes the landmark's corridor edge when the
door lies after it, and does not when it lies before. Where the sentence counts the door
from the landmark ("the second door on your right past the vase"), the marks vote for
the doors so counted instead (:mod:`app.translator.landmark_counts`); where it finds the
door across from one ("the room opposite the printer"), for the doors on the other side
of the corridor there (``across``); where it finds the door between two, for the doors
between their marks (``between``).

>>> reading("Walk on. Take the door on your left past the printer.")
Reading(side='left', order='after', count=None, seen=(), plural=False, counted_before=False, \
across=False, between=None)
>>> reading("Walk on. Take the door on your left just past the printer.").count
1
>>> reading("Go down the hall. The room you want is across from the sink.").across
True
>>> reading("Stop at the door before the vase, on the left or the right").order
'before'
>>> said = reading("Pass the vase on your left and take the second door on your right.")
>>> said.side, said.count, said.seen, said.counted_before
('right', 2, (('vase', 'left'),), False)
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from app.maps.fingerprints import per_object
from app.maps.schema import LANDMARK_TYPES, ROOM_TYPES, Edge, NavMap
from app.translator.goals import last_sentence, sentences
from app.translator.landmark_counts import (
    AFTER_WORDS,
    DOOR_SIDES,
    ORDER,
    OTHER_SIDE,
    SIDE_AFTER,
    TURN,
    Corridors,
    Origin,
    Passing,
    door_count,
    map_corridors,
)
from app.translator.plans import PlanResult

__all__ = ["ENTERS", "LANDMARK", "Marks", "Reading", "landmark_key", "map_marks",
           "marked_words", "passage", "reading", "summed"]

LANDMARK = re.compile(r"\b(?:" + "|".join(LANDMARK_TYPES) + r"|t\.v)s?\b", re.IGNORECASE)

SIDE = re.compile(r"\b(left|right)\b", re.IGNORECASE)
_ACROSS = r"(?:across\s+from|opposite(?:\s+to)?)"
# "the door across from the sink", "the sink is opposite the room"
ACROSS = re.compile(rf"\b{_ACROSS}\s+(?:(?:the|a|an|two|both)\s+){{0,2}}(?:{LANDMARK.pattern})"
                    rf"|(?:{LANDMARK.pattern})\s+(?:is|are|stands|sits)\s+"
                    rf"(?:(?:right|directly|just)\s+)?{_ACROSS}", re.IGNORECASE)
# "the door between the fridge and the clock", "in between two vases"; not "pass between"
BETWEEN = re.compile(rf"(?<!pass )(?<!passes )(?<!passing )(?<!passed )(?<!walk )"
                     rf"(?<!walking )(?<!go )(?<!going )\bbetween\s+(?:(?:the|a|an)\s+)?"
                     rf"(?:two\s+(?P<both>{LANDMARK.pattern})|(?P<one>{LANDMARK.pattern})\s+"
                     rf"and\s+(?:(?:the|a|an|another)\s+)?(?P<other>{LANDMARK.pattern}))",
                     re.IGNORECASE)
AFTER = frozenset(AFTER_WORDS)
ENTERS = DOOR_SIDES  # the side a plan that ends so enters its goal on


def passage(text: str) -> str:
    """The words a door is found by a landmark in: the last sentence, or, where it names
    no landmark and the sentence before it does, the two as one ("Walk past the printer.
    Take the next door on your left.": the door is the next on the left past the
    printer). Not where a turn or a corridor's end comes between the landmark and the
    door, in either sentence: the door is then round a corner from it.

    >>> passage("Exit left. Walk past the printer. Take the next door on your left.")
    'Walk past the printer, Take the next door on your left'
    >>> passage("Walk past the printer and turn right. Take the next door on your left.")
    'Take the next door on your left'
    >>> passage("Walk past the printer. Turn right into the second door.")
    'Turn right into the second door'
    >>> passage("Exit left. Take the door after the vase")
    'Take the door after the vase'
    """
    parts = sentences(text)
    if len(parts) < 2 or LANDMARK.search(parts[-1]) or TURN.search(parts[-1]):
        return parts[-1] if parts else ""
    marks = list(LANDMARK.finditer(parts[-2]))
    if not marks or TURN.search(parts[-2], marks[-1].end()):
        return parts[-1]
    return f"{parts[-2]}, {parts[-1]}"


def marked_words(text: str) -> frozenset[str]:
    """The landmark types :func:`passage` mentions, keyed as :func:`landmark_key` keys
    them: those a map's marks are read for."""
    return frozenset(landmark_key(m.group(0)) for m in LANDMARK.finditer(passage(text)))


def landmark_key(text: str) -> str:
    """A landmark word or type as the landmark goals key it: lower case, singular, no
    dots ("T.V.s" is "tv")."""
    return text.lower().replace(".", "").removesuffix("s")


def summed(by_word: Mapping[str, Mapping[str, int]], words: Iterable[str]) -> Counter[str]:
    """The place counts of ``words`` in ``by_word`` (word -> place -> count), added up."""
    return sum((Counter(by_word[w]) for w in words if w in by_word), Counter())


@dataclass(frozen=True)
class Reading:
    """Where the last sentence puts the door: on one side, before or after the landmark,
    and which door it is, counted after or before it
    (:func:`~app.translator.landmark_counts.door_count`)."""

    side: str | None
    order: str | None  # "before" or "after"
    count: int | None = None
    seen: tuple[tuple[str, str], ...] = ()  # (landmark word, the side it is said to be on)
    plural: bool = False  # a landmark named in the plural, counted after: "past the vases"
    counted_before: bool = False  # the door is counted before the landmark, not after
    across: bool = False  # the door is across the corridor from the landmark
    between: tuple[str, str] | None = None  # the door lies between these two landmarks

    def seen_on(self, word: str) -> str | None:
        """The side the sentence says the landmark ``word`` is on ("a vase on your left")."""
        return dict(self.seen).get(word)


def _one(found: Iterable[str]) -> str | None:
    values = set(found)
    return values.pop() if len(values) == 1 else None


def reading(text: str) -> Reading:
    """The one side (left or right) and the one order (before or after: past, beyond and
    passing are after) the :func:`passage` of ``text`` names, None where it names none or
    both; and the door it counts from a landmark, if any, after or before it, with the side
    said of that door where it says one ("the next room on your left", though it turned
    right), the sides said of the landmarks, and whether one is named in the plural; or
    whether it finds the door across from a landmark, or between which two."""
    sentence = passage(text)
    side = _one(m.group(0).lower() for m in SIDE.finditer(last_sentence(text))) or \
        _one(m.group(0).lower() for m in SIDE.finditer(sentence))  # the door's own, first
    order = _one("after" if m.group(0).lower() in AFTER else "before"
                 for m in ORDER.finditer(sentence))
    counted = door_count(sentence)
    if counted is None:
        pair = BETWEEN.search(sentence)
        between = None if pair is None else (
            (landmark_key(pair["both"]),) * 2 if pair["both"] else
            (landmark_key(pair["one"]), landmark_key(pair["other"])))
        return Reading(side, order, across=bool(ACROSS.search(sentence)), between=between)
    found = list(LANDMARK.finditer(sentence))
    seen = tuple(sorted({(landmark_key(m.group(0)), next_side.group(1).lower()) for m in found
                         if (next_side := SIDE_AFTER.match(sentence, m.end()))}))
    plural = any(m.group(0).lower().endswith("s") and m.group(0).lower() not in LANDMARK_TYPES
                 for m in found)
    return Reading(counted[1] or side, order, counted[0], seen,  # the counted door's side
                   plural and not counted[2], counted[2])


@dataclass(frozen=True)
class Marks:
    """One map's marks by landmark word: ``at`` the rooms an edge with one enters or
    leaves, ``along`` the rooms whose doors open at either end of a corridor edge with one
    (fine-grained maps), ``passed`` those corridor edges as (source, target), and
    ``origins`` the steps a door is counted from (:class:`Corridors`)."""

    at: dict[str, Counter[str]]
    along: dict[str, Counter[str]]
    passed: dict[str, frozenset[tuple[str, str]]]
    origins: dict[str, frozenset[Passing]]
    corridors: Corridors
    across: dict[str, Counter[str]]

    def votes(self, words: Iterable[str], said: Reading | None = None) -> Counter[str]:
        """The places the marks of ``words`` are by (:meth:`by`); where ``said`` counts a
        door on one side from the landmark, the places of the doors so counted from each
        mark instead, if there are any."""
        words = list(words)
        counted = self.counted(words, said)
        return counted if counted else self.by(words, said)

    def by(self, words: Iterable[str], said: Reading | None = None) -> Counter[str]:
        """The places the marks of ``words`` are by, each once a mark: where ``said``
        finds the door across from the landmark, those across the corridor from them; where
        it finds it between two, those between their marks."""
        words = list(words)
        if said is not None and said.across:
            return summed(self.across, words)
        if said is not None and said.between:
            return self._between(said)
        return summed(self.at, words) + summed(self.along, words)

    def _between(self, said: Reading) -> Counter[str]:
        """The places of the doors between a mark of each of ``said.between``, on the side
        ``said``, walking either way (:meth:`Corridors.between`)."""
        assert said.between is not None
        a, b = (self._origins(w, said) for w in said.between)
        sides = [said.side] if said.side else ["left", "right"]
        return self.corridors.between(a, b, sides) + (
            self.corridors.between(b, a, sides) if a != b else Counter())

    def counted(self, words: Iterable[str], said: Reading | None) -> Counter[str]:
        """The places of the doors ``said`` counts from the marks of ``words`` (after or
        before them, on the side it names, or on either), each once a mark; empty where it
        counts none or none is found."""
        if said is None or said.count is None:
            return Counter()
        origins = (o for w in words for o in self._origins(w, said))
        return self.corridors.counted(origins, said.side, said.count, said.counted_before)

    def _origins(self, word: str, said: Reading) -> frozenset[Origin]:
        """The steps that pass a mark of ``word`` on the side ``said`` sees it on, if any."""
        side = said.seen_on(word)
        return frozenset((source, target, at_door)
                         for source, target, on, at_door in self.origins.get(word, ())
                         if side is None or on == side)

    def ends_counted(self, words: Iterable[str], said: Reading, plan: PlanResult) -> bool:
        """Whether ``said`` counts a door from the marks of ``words`` and ``plan`` ends in
        one so counted (:meth:`Corridors.ends_counted`)."""
        if said.count is None:
            return False
        origins = [self._origins(w, said) for w in sorted(words) if w in self.origins]
        return self.corridors.ends_counted(origins, said.side, said.count, plan.path,
                                           plan.behaviors, last=said.plural,
                                           before=said.counted_before)

    def passes(self, words: Iterable[str], said: Reading, plan: PlanResult) -> int:
        """How many of the steps that pass a mark of ``words`` (on the side ``said``)
        ``plan`` takes."""
        marked = {o[:2] for w in words for o in self._origins(w, said)}
        return sum(step in marked for step in zip(plan.path, plan.path[1:], strict=False))

    def weighing(self, words: frozenset[str], said: Reading, plan: PlanResult,
                 place: str) -> int:
        """How many of the marks by ``place`` weigh ``plan``, which ends there: none if it
        enters on the other side than the one said; of those along a corridor, none if
        it passes no such edge and the door is said to lie after the landmark, or passes
        one and the door is said to lie before it."""
        entered = ENTERS.get(plan.behaviors[-1]) if plan.behaviors else None
        if said.side is not None and entered is not None and entered != said.side:
            return 0
        if said.across or said.between:
            return self.by(words, said)[place]
        counted = self.counted(words, said)
        if counted:
            return counted[place] if self.ends_counted(words, said, plan) else 0
        at = sum(self.at[w][place] for w in words if w in self.at)
        along = sum(self.along[w][place] for w in words if w in self.along)
        if along and said.order is not None:
            steps = set(zip(plan.path, plan.path[1:], strict=False))
            passes = any(steps & self.passed[w] for w in words if w in self.passed)
            if passes != (said.order == "after"):
                along = 0
        return at + along


EXITS = {"ool": "left", "oor": "right"}  # the side a room lies on, heading as its exit turns


def _across(edge: Edge, side: str, corridors: Corridors) -> set[str]:
    """The places across the corridor from a mark on ``edge`` of a fine-grained map: at a
    door, those that open on the other side at its position; along a corridor (or a turn),
    those that open at either end on the other side than the landmark's."""
    rooms, doors = corridors.rooms, corridors.doors
    room = next((n for n in (edge.target, edge.source) if n in rooms), None)
    if room is None:
        return {rooms[r] for n in (edge.source, edge.target)
                for r in doors.get((n, OTHER_SIDE[side]), ())}
    here = edge.source if room == edge.target else edge.target
    own = next((s for s in OTHER_SIDE if room in doors.get((here, s), ())),
               EXITS.get(edge.behavior))
    return {rooms[r] for r in doors.get((here, OTHER_SIDE[own]), ())} if own else set()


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
    origins: defaultdict[str, set[Passing]] = defaultdict(set)
    across: defaultdict[str, Counter[str]] = defaultdict(Counter)
    corridors = map_corridors(navmap)
    for e in navmap.edges:
        by = {rooms[n] for n in (e.source, e.target) if n in rooms}
        corridor = not by and navmap.declares_places
        near = doors[e.source] | doors[e.target] if corridor else by
        for landmark in e.landmarks:
            word = landmark_key(landmark.type)
            if corridor:  # passed, whether or not a door opens by it
                passed[word].add((e.source, e.target))
            origins[word].update(corridors.steps_past(e.source, e.target, landmark.side))
            if near:
                (along if corridor else at)[word].update(near)
            if navmap.declares_places:
                across[word].update(_across(e, landmark.side, corridors))
    return Marks(dict(at), dict(along), {w: frozenset(s) for w, s in passed.items()},
                 {w: frozenset(s) for w, s in origins.items() if s}, corridors,
                 {w: c for w, c in across.items() if c})
