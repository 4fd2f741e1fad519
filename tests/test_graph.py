"""BehavioralGraph and behavior-only tracing: lookups, execute, paths, first failing step."""

from __future__ import annotations

import pytest
from map_factory import fine_grained_doc, graph, place_level_doc

from app.graph.behavioral import BehavioralGraph, PlanError, Step, UnknownNode
from app.graph.trace import count_paths, parse_behaviors, trace_behaviors


@pytest.fixture
def g() -> BehavioralGraph:
    return graph(place_level_doc())


def test_graph_is_a_multidigraph_with_every_edge(g: BehavioralGraph) -> None:
    assert g.nx.is_multigraph() and g.nx.is_directed()
    assert g.nx.number_of_edges() == 15 and g.nx.number_of_nodes() == 7
    assert g.nx.nodes["C-1"]["type"] == "corridor"


def test_out_edges_sorted_by_behavior_then_target(g: BehavioralGraph) -> None:
    assert [(e.behavior, e.target) for e in g.out_edges("C-1")] == [
        ("cf", "C-1"), ("iol", "O-2"), ("iol", "O-3"), ("ior", "O-1"), ("lt", "C-2")]


def test_valid_behaviors_and_successors(g: BehavioralGraph) -> None:
    assert g.valid_behaviors("O-1") == {"ool", "oor"}
    assert g.valid_behaviors("C-2") == {"cf", "ior", "iol", "rt"}
    assert g.successors("C-1", "iol") == ["O-2", "O-3"]
    assert g.successors("C-1", "rt") == []


def test_unknown_node_is_a_typed_error(g: BehavioralGraph) -> None:
    with pytest.raises(UnknownNode) as err:
        g.valid_behaviors("Z-9")
    assert str(err.value) == "unknown node 'Z-9'"
    assert "Z-9" not in g


def test_execute_returns_the_node_path(g: BehavioralGraph) -> None:
    plan = [Step("oor", "C-1"), Step("cf", "C-1"), Step("lt", "C-2"), Step("ior", "R-1")]
    assert g.execute("O-1", plan) == ["O-1", "C-1", "C-1", "C-2", "R-1"]
    assert g.execute("O-1", []) == ["O-1"]


def test_execute_names_the_first_impossible_step(g: BehavioralGraph) -> None:
    with pytest.raises(PlanError) as err:
        g.execute("O-1", [("oor", "C-1"), ("rt", "C-2"), ("ior", "R-1")])
    assert err.value.index == 1
    assert str(err.value) == "step 1: 'rt' is not possible at C-1 (valid: cf, iol, ior, lt)"


def test_execute_rejects_a_wrong_target(g: BehavioralGraph) -> None:
    with pytest.raises(PlanError) as err:
        g.execute("O-1", [("oor", "C-1"), ("iol", "R-1")])
    assert err.value.index == 1
    assert err.value.reason == "'iol' from C-1 reaches O-2, O-3, not 'R-1'"


def test_execute_unknown_start(g: BehavioralGraph) -> None:
    with pytest.raises(PlanError, match="start node 'Q-1' is not in map 'two-halls'"):
        g.execute("Q-1", [])


def test_paths_on_a_place_level_map_can_be_several(g: BehavioralGraph) -> None:
    assert g.paths("O-1", ["oor", "iol"]) == [["O-1", "C-1", "O-2"], ["O-1", "C-1", "O-3"]]
    assert g.paths("O-1", ["oor", "iol"], limit=1) == [["O-1", "C-1", "O-2"]]
    assert g.paths("O-1", ["oor", "lt", "ior"]) == [["O-1", "C-1", "C-2", "R-1"]]
    assert g.paths("O-1", ["oor", "sp"]) == []


def test_paths_on_a_fine_grained_map_are_exactly_one() -> None:
    fg = graph(fine_grained_doc())
    assert fg.paths("O-1", ["oor", "cf", "cf", "iol"]) == [
        ["O-1", "C-1:0:E", "C-1:1:E", "C-1:2:E", "R-1"]]
    assert fg.paths("O-1", ["oor", "cf", "iol"]) == []


def test_reachable_sets_follow_every_branch(g: BehavioralGraph) -> None:
    sets = g.reachable_sets("O-2", ["oor", "iol", "ool"])
    assert sets == [{"O-2"}, {"C-1"}, {"O-2", "O-3"}, {"C-1"}]


def test_steps_from_path(g: BehavioralGraph) -> None:
    path = g.paths("O-1", ["oor", "lt"])[0]
    assert g.steps_from_path(["oor", "lt"], path) == [Step("oor", "C-1"), Step("lt", "C-2")]


def test_trace_names_the_first_impossible_behavior(g: BehavioralGraph) -> None:
    with pytest.raises(PlanError) as err:
        trace_behaviors(g, "O-1", ["oor", "cf", "sp", "lt"])
    assert err.value.index == 2
    assert err.value.reason == "'sp' is not possible at C-1 (valid: cf, iol, ior, lt)"


def test_trace_over_several_nodes_lists_them(g: BehavioralGraph) -> None:
    with pytest.raises(PlanError) as err:
        trace_behaviors(g, "O-1", ["oor", "iol", "ior"])
    assert err.value.index == 2
    assert err.value.reason == "'ior' is not possible at any of O-2, O-3 (valid: ool, oor)"


def test_trace_unknown_behavior_and_start(g: BehavioralGraph) -> None:
    with pytest.raises(PlanError, match=r"step 1: unknown behavior 'fly'"):
        trace_behaviors(g, "O-1", ["oor", "fly"])
    with pytest.raises(UnknownNode):
        trace_behaviors(g, "Q-1", ["oor"])


def test_count_paths_matches_enumeration(g: BehavioralGraph) -> None:
    for plan in (["oor", "iol"], ["oor", "iol", "oor", "iol"], ["oor", "lt", "rt", "iol"],
                 ["oor", "sp"], []):
        assert count_paths(g, "O-1", plan) == len(g.paths("O-1", plan))
    assert count_paths(g, "O-1", ["oor", "iol", "oor", "iol"]) == 2  # O-3 only exits ool


def test_parse_behaviors() -> None:
    assert parse_behaviors("oor cf,lt  iol") == ["oor", "cf", "lt", "iol"]
    assert parse_behaviors("  ") == []
    with pytest.raises(PlanError) as err:
        parse_behaviors("oor walk")
    assert err.value.index == 1 and "unknown behavior 'walk'" in str(err.value)
