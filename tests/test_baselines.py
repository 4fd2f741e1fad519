"""The goal + shortest-path baselines on fine-grained maps."""

from __future__ import annotations

from map_factory import fine_grained_doc, graph, navmap

from app.data.dataset import Example
from app.experiments.baselines import BASELINES, named_goal, score_baseline, shortest_plan
from app.graph.behavioral import Step


def test_the_shortest_plan_takes_fewest_steps_and_reaches_the_place() -> None:
    g = graph(fine_grained_doc())
    plan = shortest_plan(g, "O-1", "R-1")
    assert plan is not None and [s.behavior for s in plan] == ["oor", "cf", "cf", "iol"]
    assert shortest_plan(g, "R-1", "O-1") is None  # no way back on this map
    assert shortest_plan(g, "O-1", "C-1") == [Step("oor", "C-1:0:E")]  # a corridor place


def test_the_named_goal_is_the_last_named_place_on_the_map() -> None:
    g = graph(fine_grained_doc())
    assert named_goal("pass office 1 and go into room 1", g) == "R-1"
    assert named_goal("go into room 1, not room 7", g) == "R-1"  # room 7 is not on the map
    assert named_goal("walk to the end", g) is None


def test_baselines_score_named_and_gold_goals() -> None:
    doc = fine_grained_doc()
    plan = (Step("oor", "C-1:0:E"), Step("cf", "C-1:1:E"), Step("cf", "C-1:2:E"),
            Step("iol", "R-1"))
    examples = [Example("dev", 0, "fine", "O-1", "enter room 1", plan),
                Example("dev", 1, "fine", "O-1", "enter the last door", plan)]
    maps = {"fine": navmap(doc)}
    named = score_baseline(examples, maps, BASELINES["named goal + shortest path"])
    gold = score_baseline(examples, maps, BASELINES["gold goal + shortest path"])
    assert (named.em, gold.em) == (50.0, 100.0)
    assert named.gm == 50.0 and gold.gm == 100.0
