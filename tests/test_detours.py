"""The detour sets (tests/detours/detours.jsonl, detours-unseen.jsonl, detours-third.jsonl):
routes people describe that are not the shortest path to their goal. Checks the sets themselves; no
trained model is needed."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from app.data.dataset import parse_answer
from app.experiments.baselines import shortest_plan
from app.graph.behavioral import BehavioralGraph
from app.maps import load_map

ROOT = Path(__file__).resolve().parent.parent
SET = ROOT / "tests" / "detours" / "detours.jsonl"
UNSEEN = ROOT / "tests" / "detours" / "detours-unseen.jsonl"  # written after the rules of
# app/translator/goals.py for stops on the way were fixed
THIRD = ROOT / "tests" / "detours" / "detours-third.jsonl"  # after every rule there was fixed
MAPS = ROOT / "maps"
FIELDS = {"map", "start", "instruction", "plan"}
FINE_PLAN = "fine_plan"  # the same route on the map's fine-grained twin, maps/<map>-fine.json


def _items(path: Path) -> list[dict[str, str]]:
    lines = path.read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines if line.strip()]


MAIN = _items(SET)
ITEMS = MAIN + _items(UNSEEN) + _items(THIRD)
GRAPHS: dict[str, BehavioralGraph] = {}


def _graph(map_id: str) -> BehavioralGraph:
    if map_id not in GRAPHS:
        GRAPHS[map_id] = BehavioralGraph(load_map(MAPS / f"{map_id}.json"))
    return GRAPHS[map_id]


def _fine_graph(map_id: str) -> BehavioralGraph:
    return _graph(f"{map_id}-fine")


FINE_ITEMS = [item for item in ITEMS if FINE_PLAN in item]


def _ids() -> list[str]:
    return [f"{i}-{item['map']}-{item['start']}" for i, item in enumerate(ITEMS)]


def test_set_size_and_spread() -> None:
    assert len(MAIN) >= 40 and len(ITEMS) - len(MAIN) >= 21
    maps = Counter(item["map"] for item in MAIN)
    for place_level in ("lab-wing", "office-floor", "two-corridors"):
        assert maps[place_level] >= 10, maps
    starts = {(item["map"], item["start"]) for item in MAIN}
    assert len(starts) >= 30


def test_no_duplicate_instructions() -> None:
    seen = Counter(" ".join(item["instruction"].lower().split()) for item in ITEMS)
    assert [text for text, n in seen.items() if n > 1] == []


@pytest.mark.parametrize("item", ITEMS, ids=_ids())
def test_item_fields(item: dict[str, str]) -> None:
    assert FIELDS <= set(item) <= FIELDS | {FINE_PLAN}
    assert all(isinstance(item[k], str) and item[k].strip() for k in set(item))
    assert (MAPS / f"{item['map']}.json").is_file(), item["map"]
    assert item["start"] in _graph(item["map"]), item["start"]


@pytest.mark.parametrize("item", ITEMS, ids=_ids())
def test_plan_executes(item: dict[str, str]) -> None:
    graph = _graph(item["map"])
    start, steps = parse_answer(item["plan"])
    assert start == item["start"]
    assert steps, "empty plan"
    path = graph.execute(start, steps)
    assert path[-1] != start
    assert graph.require(path[-1]).type not in ("corridor", "hall"), "a detour ends in a room"


@pytest.mark.parametrize("item", ITEMS, ids=_ids())
def test_plan_is_not_the_shortest(item: dict[str, str]) -> None:
    graph = _graph(item["map"])
    start, steps = parse_answer(item["plan"])
    gold = [s.behavior for s in steps]
    shortest = shortest_plan(graph, start, graph.place(steps[-1].target))
    assert shortest is not None
    best = [s.behavior for s in shortest]
    assert gold != best
    # More than corridor-following: the route differs even with every cf step left out.
    assert [b for b in gold if b != "cf"] != [b for b in best if b != "cf"]
    assert len(gold) > len(best)


def test_every_item_has_a_fine_plan_on_its_maps_twin() -> None:
    assert FINE_ITEMS == ITEMS
    assert all((MAPS / f"{item['map']}-fine.json").is_file() for item in ITEMS)


@pytest.mark.parametrize("item", FINE_ITEMS, ids=[f"{i['map']}-{i['start']}" for i in FINE_ITEMS])
def test_fine_plan_is_the_place_level_plan_lifted_onto_the_twin(item: dict[str, str]) -> None:
    fine = _fine_graph(item["map"])
    start, steps = parse_answer(item[FINE_PLAN])
    assert start == item["start"]
    path = fine.execute(start, steps)
    _, place_steps = parse_answer(item["plan"])
    # The twins are the place-level maps' layouts refined (navplan maps refine --from-layout),
    # so the two plans agree step for step, cf counts included.
    assert [(s.behavior, fine.place(t)) for s, t in zip(steps, path[1:], strict=True)] == \
        [(s.behavior, s.target) for s in place_steps]
    assert fine.lift(start, place_steps) == list(steps)
    shortest = shortest_plan(fine, start, fine.place(path[-1]))
    assert shortest is not None and len(steps) > len(shortest)
