"""Rooms an instruction names, and plans that end in the room it names.

People often name where they want to go ("... and enter office 11 on your right"). A
model that reads the words may still end in the door before it. With *named goals*, a
plan whose goal is not the room the instruction's last sentence names by type and number
gives way to the likeliest plan of a small beam that ends there; when no plan of the
beam does, the model's plan stands. The route stays the model's (a detour stays a
detour): only its end is held to the name.

>>> named_room("pass office 1 and go into room 1", {"O-1", "R-1"})
'R-1'
>>> named_room("go into room 1, not room 7", {"R-1"})  # room 7 is not on the map
'R-1'
>>> named_goal("Leave Office-2. Then enter the kitchen.", {"O-2", "K-0"})  # names no room
>>> named_goal("Leave the lab. Office-5 is the second door on the left.", {"O-5"})
'O-5'
"""

from __future__ import annotations

import re
from collections.abc import Callable, Container, Sequence
from dataclasses import replace

from app.translator.plans import PlanJob, PlanResult

__all__ = ["RERANK_BEAM", "honour_named_goals", "last_sentence", "named_goal", "named_room"]

PREFIX = {"office": "O", "room": "R", "kitchen": "K", "bathroom": "B", "lab": "L"}
NAMED = re.compile(r"\b(office|room|kitchen|bathroom|lab)\s*-?\s*(?:number\s*)?(\d+)\b",
                   re.IGNORECASE)
SENTENCE_END = re.compile(r"[.!?;]+(?:\s+|$)")
RERANK_BEAM = 4  # the beam a greedy plan is re-planned with when it misses the named room


def named_room(text: str, nodes: Container[str]) -> str | None:
    """The last room ``text`` names by type and number ("office 5", "Room-8") that
    ``nodes`` holds."""
    for kind, number in reversed(NAMED.findall(text)):
        node = f"{PREFIX[kind.lower()]}-{int(number)}"
        if node in nodes:
            return node
    return None


def last_sentence(text: str) -> str:
    """The last non-empty sentence of ``text`` (split at ``.``, ``!``, ``?`` and ``;``).

    >>> last_sentence('"Exit the room. Enter office 3 on the left."')
    'Enter office 3 on the left'
    """
    parts = [p.strip() for p in SENTENCE_END.split(text.strip().strip('"'))]
    return next((p for p in reversed(parts) if p), "")


def named_goal(instruction: str, nodes: Container[str]) -> str | None:
    """The room the instruction's last sentence names that the map holds, or None."""
    return named_room(last_sentence(instruction), nodes)


def _goal_of(job: PlanJob) -> str | None:
    text = last_sentence(job.instruction)
    if NAMED.search(text) is None:  # most instructions: no set of node ids to build
        return None
    return named_room(text, {n.id for n in job.map.nodes})


NOTE = ("ends in {goal}, the room the instruction's last sentence names; the model's "
        "likeliest plan ended in {was}")


def _ending_in(goal: str, result: PlanResult) -> PlanResult | None:
    """The likeliest of ``result`` and its alternatives that ends in ``goal``."""
    return next((c for c in (result, *result.alternatives) if c.goal == goal), None)


def honour_named_goals(requests: Sequence[PlanJob], results: list[PlanResult],
                       replan: Callable[[list[PlanJob]], list[PlanResult]]
                       ) -> list[PlanResult]:
    """``results`` with each plan that misses its instruction's named room replaced by the
    likeliest beam plan that ends there. A request of beam 1 is planned again by
    ``replan`` with :data:`RERANK_BEAM` (and still answers one plan); a larger beam's own
    alternatives are searched."""
    missed = {i: goal for i, (job, res) in enumerate(zip(requests, results, strict=True))
              if (goal := _goal_of(job)) is not None and res.goal != goal}
    narrow = [i for i in missed if requests[i].beam_size < RERANK_BEAM]
    wider = dict(zip(narrow, replan([replace(requests[i], beam_size=RERANK_BEAM)
                                     for i in narrow]) if narrow else [], strict=True))
    out = list(results)
    for i, goal in missed.items():
        source = wider.get(i, results[i])  # the beam searched for a plan ending there
        best = _ending_in(goal, source)
        if best is None:
            continue
        others = [c for c in (results[i], *results[i].alternatives) if c is not best]
        out[i] = replace(best, warnings=[*source.warnings,
                                         NOTE.format(goal=goal, was=results[i].goal)],
                         alternatives=others[: len(results[i].alternatives)]
                         if requests[i].beam_size > 1 else [])
    return out
