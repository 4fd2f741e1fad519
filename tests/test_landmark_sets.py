"""The landmark sets (tests/landmarks/): directions on the bundled maps whose last
sentence finds the goal by a landmark the map marks. Checks the sets themselves; no
trained model is needed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.data.dataset import parse_answer
from app.graph.behavioral import BehavioralGraph
from app.maps import load_map
from app.translator.landmark_goals import asked, marks_asked
from app.translator.landmark_marks import map_marks, marked_words, reading
from app.translator.plans import PlanJob

ROOT = Path(__file__).resolve().parent.parent
SETS = {name: ROOT / "tests" / "landmarks" / f"{name}.jsonl"
        for name in ("landmarks", "landmarks-second", "landmarks-third",
                     "landmarks-counted", "landmarks-counted-second",
                     "landmarks-counted-third", "landmarks-counted-before",
                     "landmarks-counted-last", "landmarks-across",
                     "landmarks-across-second", "landmarks-counted-sides",
                     "landmarks-counted-sides-second", "landmarks-between",
                     "landmarks-between-second", "landmarks-previous",
                     "landmarks-previous-second", "landmarks-counted-either")}
MAPS = ROOT / "maps"
FIELDS = {"map", "start", "instruction", "plan", "fine_plan"}


def _items(path: Path) -> list[dict[str, str]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()
            if line.strip()]


ITEMS = [(name, item) for name, path in SETS.items() for item in _items(path)]
IDS = [f"{name}-{i}-{item['map']}-{item['start']}" for i, (name, item) in enumerate(ITEMS)]
GRAPHS: dict[str, BehavioralGraph] = {}


def _graph(map_id: str) -> BehavioralGraph:
    if map_id not in GRAPHS:
        GRAPHS[map_id] = BehavioralGraph(load_map(MAPS / f"{map_id}.json"))
    return GRAPHS[map_id]


def test_set_sizes_spread_and_no_repeats() -> None:
    sizes = {name: sum(n == name for n, _ in ITEMS) for name in SETS}
    assert sizes == {"landmarks": 24, "landmarks-second": 12, "landmarks-third": 12,
                     "landmarks-counted": 12, "landmarks-counted-second": 12,
                     "landmarks-counted-third": 12, "landmarks-counted-before": 12,
                     "landmarks-counted-last": 12, "landmarks-across": 12,
                     "landmarks-across-second": 12, "landmarks-counted-sides": 12,
                     "landmarks-counted-sides-second": 12, "landmarks-between": 12,
                     "landmarks-between-second": 12, "landmarks-previous": 12,
                     "landmarks-previous-second": 12, "landmarks-counted-either": 12}
    assert {item["map"] for _, item in ITEMS} == {"office-floor", "lab-wing", "two-corridors"}
    texts = [" ".join(item["instruction"].lower().split()) for _, item in ITEMS]
    assert len(set(texts)) == len(texts)


@pytest.mark.parametrize(("name", "item"), ITEMS, ids=IDS)
def test_the_fine_plan_runs_and_projects_onto_the_place_level_plan(
        name: str, item: dict[str, str]) -> None:
    assert set(item) == FIELDS
    fine = _graph(f"{item['map']}-fine")
    start, steps = parse_answer(item["fine_plan"])
    assert start == item["start"]
    path = fine.execute(start, steps)
    assert fine.require(path[-1]).type not in ("corridor", "hall")
    place_start, place_steps = parse_answer(item["plan"])
    assert place_start == start
    _graph(item["map"]).execute(start, place_steps)
    assert [(s.behavior, fine.place(s.target)) for s in steps] == \
        [(s.behavior, s.target) for s in place_steps]


@pytest.mark.parametrize(("name", "item"), ITEMS, ids=IDS)
def test_the_doors_passage_names_no_room_but_a_landmark_the_map_marks(
        name: str, item: dict[str, str]) -> None:
    """The last sentence, or in the sets "previous" the one before it as well."""
    navmap = _graph(f"{item['map']}-fine").map
    job = PlanJob(navmap, item["start"], item["instruction"])
    assert (marks_asked(job) if name.startswith("landmarks-previous") else asked(job))
    text = item["instruction"]
    assert map_marks(navmap).votes(marked_words(text), reading(text))


def test_some_goals_are_not_by_the_landmark_the_sentence_mentions() -> None:
    """Landmarks passed on the way: the plan must not be drawn to them."""
    away = []
    for _, item in ITEMS:
        navmap = _graph(f"{item['map']}-fine").map
        marked = map_marks(navmap).votes(marked_words(item["instruction"]))
        goal = parse_answer(item["fine_plan"])[1][-1].target
        if goal not in marked:
            away.append(item["start"])
    assert len(away) >= 10
