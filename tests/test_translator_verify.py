"""The Baseline's DFS path verification and the node-path helpers."""

from __future__ import annotations

from translator_fixture import fixture_map

from app.graph.behavioral import BehavioralGraph
from app.translator.decoding.constraints import BEHAVIOR_INDEX, OUTPUT_VOCAB
from app.translator.decoding.paths import most_likely_path, plan_nodes
from app.translator.decoding.verify import verify_plan

GRAPH = BehavioralGraph(fixture_map())


def test_valid_plan_is_kept() -> None:
    v = verify_plan(GRAPH, "O-1", ["oor", "lt", "ior"])
    assert (v.behaviors, v.changed, v.valid) == (["oor", "lt", "ior"], 0, True)


def test_one_wrong_behavior_is_fixed() -> None:
    wrong = ["oor", "rt", "ior"]  # there is no rt from C-1
    assert not GRAPH.reachable_sets("O-1", wrong)[-1]
    v = verify_plan(GRAPH, "O-1", wrong)
    assert v.valid and v.changed == 1
    assert sum(a != b for a, b in zip(v.behaviors, wrong, strict=True)) == 1
    assert GRAPH.reachable_sets("O-1", v.behaviors)[-1]
    # Without decoder probabilities the alternatives go alphabetically: cf, iol, ior, lt.
    assert v.behaviors == ["oor", "cf", "ior"]


def test_alternatives_follow_the_decoder_probabilities() -> None:
    # Step 2 must change; cf and lt and iol/ior are all possible from C-1. The fix
    # takes the one the decoder liked most, provided the rest of the plan still runs.
    probs = [[-5.0] * len(OUTPUT_VOCAB) for _ in range(3)]
    probs[1][BEHAVIOR_INDEX["cf"]] = -0.1
    v = verify_plan(GRAPH, "O-1", ["oor", "rt", "iol"], log_probs=probs)
    assert v.behaviors == ["oor", "cf", "iol"] and v.changed == 1
    probs[1][BEHAVIOR_INDEX["cf"]] = -5.0
    probs[1][BEHAVIOR_INDEX["lt"]] = -0.1
    v = verify_plan(GRAPH, "O-1", ["oor", "rt", "iol"], log_probs=probs)
    assert v.behaviors == ["oor", "lt", "iol"]  # C-2 iol K-1 exists


def test_gives_up_beyond_the_change_budget() -> None:
    wrong = ["chl", "chr", "chs", "chl"]  # none of these exist on this map
    v = verify_plan(GRAPH, "O-1", wrong, max_changes=3)
    assert not v.valid and v.behaviors == wrong
    assert verify_plan(GRAPH, "O-1", wrong, max_changes=4).valid


def test_plan_nodes_and_most_likely_path_on_a_branching_map() -> None:
    path, end = plan_nodes(GRAPH, "O-1", ["oor", "iol"])
    assert path is None and end == {"O-2", "O-3"}
    triplets = [("O-1", "oor", "C-1"), ("C-1", "iol", "O-2"), ("C-1", "iol", "O-3")]
    attention = [[0.9, 0.05, 0.05], [0.1, 0.2, 0.7]]
    assert most_likely_path(GRAPH, "O-1", ["oor", "iol"], attention, triplets) == [
        "O-1", "C-1", "O-3"]
    attention[1] = [0.1, 0.7, 0.2]
    assert most_likely_path(GRAPH, "O-1", ["oor", "iol"], attention, triplets)[-1] == "O-2"
    assert most_likely_path(GRAPH, "O-1", ["oor", "chl"], attention, triplets) is None
