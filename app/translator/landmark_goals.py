"""Goals remembered by landmark words: where a map's instructions that mention one ended.

The dataset's maps carry no landmarks, yet an instruction whose last sentence names no
room mostly finds its door by one ("enter the door just past the vase"). On a map that
training covered, the words still tell something: the training instructions whose last
sentence mentions a vase end at a few places of that map, near where the vase stands. A
:class:`LandmarkGoals` table counts them, per map (by :func:`map_key`, its triplets) and
landmark word. A plan whose last sentence names no room but such a word, and that does not
already end in the words' likeliest place, is searched again with a beam of :data:`BEAM`,
and the plan with the highest

    log P(plan | words) + weight * log P(goal place | map, landmark words)

is served, the second term smoothed over the places the words were seen to end at (and
one more for every other place). A map's own driven routes that carry the instruction
given for them (``Route.instruction``) are counted the same way (:func:`route_goals`), so
a building a user has described routes in gains too. A map that carries landmarks on its
edges counts as well the places by each landmark it marks, where the plan agrees with
what the last sentence says of the door (:mod:`app.translator.landmark_marks`; with the
sentence before it, where only that one names the landmark), so a new building gains
from its map alone; where the sentence counts the door from a landmark
("the second door on your right past the vase"), the served plan enters the door so
counted if a search finds one (:mod:`app.translator.landmark_counts`). A map none of the
three knows is planned as before.

>>> sorted(landmark_words("Exit office 2. Enter the door after the two Vases on your left"))
['vase']
>>> goals = LandmarkGoals({7: {"vase": {"O-1": 3, "O-2": 1}}})
>>> round(goals.log_prior(goals.votes(7, {"vase"}), "O-1"), 3), goals.votes(8, {"vase"})
(-0.379, Counter())
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph
from app.maps.fingerprints import per_object
from app.maps.schema import NavMap
from app.translator.goals import Named, last_sentence
from app.translator.landmark_counts import ORDINAL_NAMES
from app.translator.landmark_marks import (
    LANDMARK,
    Marks,
    Reading,
    landmark_key,
    map_marks,
    marked_words,
    reading,
    summed,
)
from app.translator.models.mapkeys import map_key
from app.translator.plans import PlanJob, PlanResult

__all__ = ["BEAM", "COUNTED_BEAM", "COUNTING_BEAM", "FILE", "LANDMARK", "SMOOTHING", "WEIGHT",
           "LandmarkGoals", "Votes", "asked", "known_votes", "landmark_words", "marks_asked",
           "prefer_landmark_goals", "route_goals"]

FILE = "landmark_goals.json"  # its name in a model folder (app.translator.store)
BEAM = 4  # the beam a plan is searched again with; 8 scored within a plan of it on dev
COUNTED_BEAM = 8  # and where that beam enters no door the last sentence says exactly
COUNTING_BEAM = 16  # and where that one enters no door it counts from a landmark: the
# model may hold the door so counted from the start far likelier
WEIGHT = 2.0  # the prior's weight against the model's log-probability, and its
SMOOTHING = 0.25  # add-k smoothing: both chosen on dev (benchmarks/landmark_weights.py)


def landmark_words(text: str) -> frozenset[str]:
    """The landmark types the last sentence of ``text`` mentions, as
    :func:`~app.translator.landmark_marks.landmark_key` keys them."""
    return frozenset(landmark_key(m.group(0)) for m in LANDMARK.finditer(last_sentence(text)))


@dataclass(frozen=True)
class LandmarkGoals:
    """Map key -> landmark word -> goal place -> how many training instructions whose last
    sentence mentions the word end there."""

    counts: Mapping[int, Mapping[str, Mapping[str, int]]]
    weight: float = WEIGHT
    smoothing: float = SMOOTHING

    @classmethod
    def learn(cls, examples: Iterable[Example], maps: Mapping[str, NavMap],
              **settings: float) -> LandmarkGoals:
        """Count the goal places of ``examples`` whose last sentence names no room of the
        map but mentions a landmark (the instructions the table is asked about)."""
        by_map: defaultdict[str, list[Example]] = defaultdict(list)
        for e in examples:
            by_map[e.map_id].append(e)
        counts: dict[int, dict[str, dict[str, int]]] = {}
        for map_id, group in by_map.items():
            graph = BehavioralGraph(maps[map_id])
            tally = _tally((PlanJob(graph.map, e.start, e.instruction), graph.place(e.goal))
                           for e in group)
            if tally:
                counts[map_key(graph)] = {w: dict(c) for w, c in tally.items()}
        return cls(counts, **settings)

    @property
    def pairs(self) -> int:
        """How many (map, word) pairs the table counts."""
        return sum(len(by) for by in self.counts.values())

    def votes(self, key: int, words: Iterable[str]) -> Counter[str]:
        """The goal places the words were seen to end at on the map of ``key``, summed."""
        return summed(self.counts.get(key, {}), words)

    def log_prior(self, votes: Counter[str], place: str, unmarked: int = 0) -> float:
        """The smoothed log-probability of ``place`` under ``votes``, less ``unmarked`` of
        its own votes."""
        k, seen = self.smoothing, len(votes) + 1  # the places seen, and one for the rest
        return math.log((votes.get(place, 0) - unmarked + k) / (sum(votes.values()) + k * seen))

    def to_dict(self) -> dict[str, Any]:
        return {"weight": self.weight, "smoothing": self.smoothing,
                "maps": {str(k): {w: dict(sorted(c.items())) for w, c in sorted(by.items())}
                         for k, by in sorted(self.counts.items())}}

    @classmethod
    def from_dict(cls, doc: Any) -> LandmarkGoals:
        """Parse :meth:`to_dict`'s form; ValueError naming what is wrong."""
        if not isinstance(doc, dict) or not isinstance(doc.get("maps"), dict):
            raise ValueError("expected an object with 'maps', 'weight' and 'smoothing'")
        weight, smoothing = doc.get("weight"), doc.get("smoothing")
        for name, value in (("weight", weight), ("smoothing", smoothing)):
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    0 < value < 1e6):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        counts: dict[int, dict[str, dict[str, int]]] = {}
        for key, by_word in doc["maps"].items():
            if not key.isdigit() or not isinstance(by_word, dict):
                raise ValueError(f"maps: {key!r} is not a map key with its words")
            for word, places in by_word.items():
                if not isinstance(places, dict) or not all(
                        isinstance(n, int) and not isinstance(n, bool) and n > 0
                        for n in places.values()):
                    raise ValueError(f"maps.{key}.{word}: expected place -> positive count")
            counts[int(key)] = by_word
        return cls(counts, float(weight), float(smoothing))  # type: ignore[arg-type]


def asked(job: PlanJob) -> bool:
    """Whether the table is asked about ``job``: its last sentence mentions a landmark but
    names no room to end in (:class:`app.translator.goals.Named`)."""
    return bool(landmark_words(job.instruction)) and _names_no_room(job)


def _names_no_room(job: PlanJob) -> bool:
    """Whether the last sentence names no room to end in (:class:`Named`)."""
    named = Named.of(job)
    return named is None or (named.goal is None and named.kind is None)


def _tally(ended: Iterable[tuple[PlanJob, str]]) -> dict[str, Counter[str]]:
    """Landmark word -> goal place -> how many of the (instruction, place it ended in)
    pairs the table is asked about (:func:`asked`) mention the word and end there."""
    out: defaultdict[str, Counter[str]] = defaultdict(Counter)
    for job, place in ended:
        if asked(job):
            for word in landmark_words(job.instruction):
                out[word][place] += 1
    return dict(out)


@per_object
def route_goals(navmap: NavMap) -> dict[str, Counter[str]]:
    """:func:`_tally` of the map's routes that carry an instruction, by the place each
    ends in."""
    index = navmap.node_index()
    described = [(r.tokens(), r.instruction) for r in navmap.routes or ()
                 if r.instruction is not None]
    return _tally((PlanJob(navmap, tokens[0], words), index[tokens[-1]].place_id)
                  for tokens, words in described if tokens and tokens[-1] in index)


@dataclass(frozen=True)
class Votes:
    """The goal places a job's landmark ``words`` lead to on its map: ``remembered`` where
    instructions that mention them ended (the table's and the map's described routes'),
    and by the landmarks the map ``marks`` (:mod:`app.translator.landmark_marks`), which
    weigh only the plans that agree with what the last sentence ``said``."""

    remembered: Counter[str]
    marks: Marks
    words: frozenset[str]
    said: Reading

    @cached_property
    def marked(self) -> Counter[str]:
        return self.counted or self.marks.by(self.words, self.said)

    @cached_property
    def counted(self) -> Counter[str]:
        """The places of the doors the last sentence counts from the marks, if any
        (:meth:`Marks.counted`)."""
        return self.marks.counted(self.words, self.said)

    @cached_property
    def total(self) -> Counter[str]:
        return self.remembered + self.marked

    @property
    def counts(self) -> bool:
        """Whether the last sentence counts a door from a landmark the map marks, and the
        map has such a door."""
        return bool(self.counted)

    def ends_counted(self, plan: PlanResult) -> bool:
        """Whether ``plan`` ends in a door counted as the last sentence says."""
        return self.counts and self.marks.ends_counted(self.words, self.said, plan)

    @property
    def exact(self) -> bool:
        """Whether the last sentence says which door the marks lead to: one it counts
        from a landmark, one across the corridor from it, or one between two, and the map
        has such a door."""
        return self.counts or ((self.said.across or self.said.between is not None)
                               and bool(self.marked))

    def meets(self, plan: PlanResult) -> bool:
        """Whether ``plan`` ends in the door the last sentence says (:attr:`exact`)."""
        if self.counts:
            return self.ends_counted(plan)
        return self.exact and self.marks.weighing(self.words, self.said, plan, plan.goal) > 0

    def counted_first(self, plans: Sequence[PlanResult]) -> list[PlanResult]:
        """Those of ``plans`` that end in the door the last sentence says (:attr:`exact`;
        where it counts past a landmark named in the plural, those that pass the most of
        its marks), or all of them where none does."""
        counted = [p for p in plans if self.meets(p)]
        if counted and self.counts and self.said.plural:
            most = max(self.marks.passes(self.words, self.said, p) for p in counted)
            counted = [p for p in counted if self.marks.passes(self.words, self.said, p) == most]
        return counted or list(plans)

    def settled(self, plan: PlanResult, place: str) -> bool:
        """Whether ``plan``, which ends in ``place``, is left as it is: it ends in a door
        counted as the last sentence says (past a landmark named in the singular: past
        several, a plan that passes more may count from a later one), or, where the
        sentence counts none, the votes that weigh it are as many as any place has (else
        a search can only favour it)."""
        if self.counts:
            return self.ends_counted(plan) and not self.said.plural
        return not self.total or self.weighs(plan, place) >= max(self.total.values())

    def weighs(self, plan: PlanResult, place: str) -> int:
        """The votes for ``place`` that weigh ``plan``, which ends there."""
        return self.total.get(place, 0) - self.unmarked(plan, place)

    def unmarked(self, plan: PlanResult, place: str) -> int:
        """The votes for ``place`` that do not weigh ``plan``, which ends there: the map's
        marks by it that the plan does not agree with (:meth:`Marks.weighing`)."""
        if place not in self.marked:
            return 0
        return self.marked[place] - self.marks.weighing(self.words, self.said, plan, place)

    def why(self, place: str, said: str) -> str:
        """Why a plan was held to end in ``place``, for its warning."""
        parts = []
        if self.remembered:
            parts.append(f"of the instructions known on this map whose last sentence "
                         f"mentions a {said}, {self.remembered.get(place, 0)} of "
                         f"{sum(self.remembered.values())} ended there")
        if self.marked and self.counts:
            order = "before" if self.said.counted_before else "after"
            side = f" on the {self.said.side}" if self.said.side else ""
            door = f"door{side} {order} a {said} the map marks"
            parts.append(f"it is the {ORDINAL_NAMES[self.said.count or 1]} {door}"
                         if place in self.marked else
                         f"the {ORDINAL_NAMES[self.said.count or 1]} {door} is "
                         f"{' or '.join(sorted(self.marked))}")
        elif self.marked and self.said.between:
            pair = " and a ".join(self.said.between)
            parts.append(f"it lies between a {pair} the map marks" if place in self.marked
                         else f"between a {pair} the map marks lie "
                         f"{', '.join(sorted(self.marked))}")
        elif self.marked:
            by = "across from" if self.said.across else "by"
            parts.append(f"the map marks a {said} {by} it" if place in self.marked else
                         f"the map marks a {said} {by} {', '.join(sorted(self.marked))}")
        return "; ".join(parts)


def marks_asked(job: PlanJob) -> bool:
    """Whether the map's marks are asked about ``job`` where the table is not
    (:func:`asked`): its last sentence names no room, and the sentence before it mentions
    a landmark the map marks (:func:`~app.translator.landmark_marks.passage`)."""
    words = marked_words(job.instruction) - landmark_words(job.instruction)
    return any(w in map_marks(job.map).origins for w in words) and _names_no_room(job)


def known_votes(goals: LandmarkGoals, job: PlanJob, graph: BehavioralGraph) -> Votes:
    """The goal places the job's landmark words led to on its map: in the table's
    training instructions and in the map's described routes, summed, for those of the
    last sentence; and by the landmarks the map marks, for those of the door's passage
    (the last sentence, or the one before it as well)."""
    words = landmark_words(job.instruction)
    return Votes(goals.votes(map_key(graph), words) + summed(route_goals(job.map), words),
                 map_marks(job.map), marked_words(job.instruction), reading(job.instruction))


def _beams(requests: Sequence[PlanJob], results: list[PlanResult], votes: dict[int, Votes],
           replan: Callable[[list[PlanJob]], list[PlanResult]]) -> dict[int, PlanResult]:
    """The plan, with its alternatives, that each plan in ``votes`` is chosen among: a
    search again with a beam of :data:`BEAM` (a wider request has its own), of
    :data:`COUNTED_BEAM` where the last sentence says a door (:attr:`Votes.exact`) that
    beam does not enter, and of :data:`COUNTING_BEAM` where it counts the door from a
    landmark (:attr:`Votes.counts`) and the beam before enters none so counted. Not for
    doors across from a landmark or between two: a wider beam finds plans that turn
    back to a door that the words, read the other way round, also fit."""
    def again(rows: list[int], beam: int) -> dict[int, PlanResult]:
        jobs = [replace(requests[i], beam_size=beam) for i in rows]
        return dict(zip(rows, replan(jobs) if rows else [], strict=True))

    beams = {i: results[i] for i in votes}
    beams.update(again([i for i in votes if requests[i].beam_size < BEAM], BEAM))
    widths: list[tuple[int, Callable[[Votes], bool]]] = [
        (COUNTED_BEAM, lambda v: v.exact), (COUNTING_BEAM, lambda v: v.counts)]
    for wider, asks in widths:
        beams.update(again([i for i, v in votes.items() if asks(v)
                            and requests[i].beam_size < wider
                            and not any(v.meets(c) for c in (beams[i], *beams[i].alternatives))],
                           wider))
    return beams


def prefer_landmark_goals(requests: Sequence[PlanJob], results: list[PlanResult],
                          replan: Callable[[list[PlanJob]], list[PlanResult]],
                          goals: LandmarkGoals, graph: Callable[[NavMap], BehavioralGraph]
                          ) -> list[PlanResult]:
    """``results`` with each plan the table (or its map's described routes,
    :func:`route_goals`, or the landmarks it marks) is asked about
    (:func:`asked`) and knows the map and words of replaced by the plan of a :data:`BEAM`
    search that scores highest with the prior, unless it is settled already
    (:meth:`Votes.settled`); where the last sentence counts a door from a landmark, a
    plan that ends in the door so counted comes first; a plan held to the rooms the words
    name on the way stays held."""
    votes: dict[int, tuple[Votes, BehavioralGraph]] = {}
    for i, job in enumerate(requests):
        if asked(job) or marks_asked(job):
            g = graph(job.map)
            v = known_votes(goals, job, g)
            place = g.place(results[i].goal)
            if not v.settled(results[i], place):
                votes[i] = (v, g)
    if not votes:
        return results
    beams = _beams(requests, results, {i: v for i, (v, _) in votes.items()}, replan)
    out = list(results)
    for i in votes:
        beam = beams[i]
        v, g = votes[i]
        named = Named.of(requests[i])
        candidates = [c for c in (results[i], beam, *beam.alternatives)
                      if named is None or named.met_by(c) or c is results[i]]
        candidates = v.counted_first(candidates)  # the door the words say exactly, if any

        def score(c: PlanResult, v: Votes = v, g: BehavioralGraph = g) -> float:
            place = g.place(c.goal)
            return c.score + goals.weight * goals.log_prior(v.total, place,
                                                            v.unmarked(c, place))

        best = max(candidates, key=score)
        if best is results[i] or best.path == results[i].path:
            continue
        said = " or ".join(sorted(v.words))
        place = g.place(best.goal)
        others = [c for c in (results[i], *results[i].alternatives) if c is not best]
        out[i] = replace(best, warnings=[
            *results[i].warnings,
            f"ends in {place}: {v.why(place, said)}; the model's likeliest plan ended in "
            f"{results[i].goal}"],
            alternatives=others[: len(results[i].alternatives)]
            if requests[i].beam_size > 1 else [], held=(*results[i].held, "landmark_goals"))
    return out
