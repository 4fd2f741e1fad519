"""Plan metrics on hand-computed cases: EM, F1, ED, GM and the corpus summary."""

from __future__ import annotations

import json

import pytest

from app.graph.behavioral import BehavioralGraph
from app.maps.schema import NavMap
from app.translator.metrics import (
    CorpusItem,
    MetricsError,
    alignment,
    cf_run_pairs,
    cf_run_summary,
    edit_distance,
    exact_match,
    f1,
    goal_match,
    only_cf_counts_differ,
    predicted_goals,
    score_corpus,
)


@pytest.fixture
def branching() -> BehavioralGraph:
    """O-1 -oor-> C-1; C-1 -ior-> R-1 and C-1 -ior-> O-2 (a place-level branch)."""
    return BehavioralGraph(NavMap.model_validate({"id": "b", "nodes": [
        {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"},
        {"id": "R-1", "type": "room"}, {"id": "O-2", "type": "office"},
        {"id": "C-2", "type": "corridor"}],
        "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
                  {"source": "C-1", "behavior": "cf", "target": "C-1"},
                  {"source": "C-1", "behavior": "lt", "target": "C-2"},
                  {"source": "C-2", "behavior": "iol", "target": "R-1"},
                  {"source": "C-1", "behavior": "ior", "target": "R-1"},
                  {"source": "C-1", "behavior": "ior", "target": "O-2"}]}))


def test_exact_match() -> None:
    assert exact_match(["oor", "cf", "lt"], ["oor", "cf", "lt"]) == 1.0
    assert exact_match(["oor", "cf"], ["oor", "cf", "lt"]) == 0.0
    assert exact_match(["cf", "oor"], ["oor", "cf"]) == 0.0  # order matters
    assert exact_match([], []) == 1.0
    assert exact_match([], ["oor"]) == 0.0


def test_f1_multiset_overlap() -> None:
    # pred: oor cf cf lt ; gold: oor cf lt lt iol. overlap = oor + cf + lt = 3.
    # P = 3/4, R = 3/5, F1 = 2 * .75 * .6 / 1.35 = 2/3
    assert f1(["oor", "cf", "cf", "lt"], ["oor", "cf", "lt", "lt", "iol"]) == pytest.approx(2 / 3)
    assert f1(["cf", "oor"], ["oor", "cf"]) == 1.0  # order does not matter for F1
    assert f1(["rt"], ["lt"]) == 0.0


def test_f1_empty_cases() -> None:
    assert f1([], ["oor", "lt"]) == 0.0
    assert f1(["oor"], []) == 0.0
    assert f1([], []) == 1.0


def test_edit_distance() -> None:
    assert edit_distance(["oor", "cf", "lt"], ["oor", "cf", "lt"]) == 0
    assert edit_distance(["oor", "rt", "lt"], ["oor", "cf", "lt"]) == 1  # one substitution
    assert edit_distance(["oor", "lt"], ["oor", "cf", "lt"]) == 1  # one insertion
    assert edit_distance(["oor", "cf", "cf", "lt"], ["oor", "lt"]) == 2  # two deletions
    assert edit_distance([], ["oor", "cf", "lt"]) == 3
    assert edit_distance(["oor", "cf"], []) == 2
    assert edit_distance(["lt", "oor"], ["oor", "lt"]) == 2  # a swap costs two


def test_alignment_lists_substitutions_misses_and_extras() -> None:
    assert alignment(["oor", "rt"], ["oor", "lt", "iol"]) in (
        [("oor", "oor"), ("lt", "rt"), ("iol", None)],
        [("oor", "oor"), ("lt", None), ("iol", "rt")],
    )
    assert alignment([], ["cf"]) == [("cf", None)]
    assert alignment(["cf"], []) == [(None, "cf")]


def test_goal_match_single_ambiguous_empty() -> None:
    assert goal_match({"R-1"}, "R-1") == 1.0
    assert goal_match({"O-2"}, "R-1") == 0.0
    assert goal_match({"R-1", "O-2"}, "R-1") == 0.0  # ambiguous: not counted
    assert goal_match(set(), "R-1") == 0.0  # does not execute


def test_predicted_goals_on_branching_map(branching: BehavioralGraph) -> None:
    assert predicted_goals(branching, "O-1", ["oor", "lt", "iol"]) == {"R-1"}
    assert predicted_goals(branching, "O-1", ["oor", "ior"]) == {"R-1", "O-2"}
    assert predicted_goals(branching, "O-1", ["oor", "rt"]) == frozenset()
    assert predicted_goals(branching, "O-1", []) == {"O-1"}


def test_score_corpus_hand_computed(branching: BehavioralGraph) -> None:
    gold = ["oor", "lt", "iol"]
    items = [
        # exact and unambiguous: EM 1, F1 1, ED 0, GM 1
        CorpusItem.from_behaviors(branching, "O-1", gold, gold, "R-1"),
        # ambiguous end {R-1, O-2}: EM 0, F1 = 2*(1/2)*(1/3)/(5/6) = 0.4, ED 2, GM 0
        CorpusItem.from_behaviors(branching, "O-1", ["oor", "ior"], gold, "R-1"),
        # cannot execute (rt at C-1): EM 0, F1 = 2*(2/3)*(2/3)/(4/3) = 2/3, ED 1, GM 0, invalid
        CorpusItem.from_behaviors(branching, "O-1", ["oor", "rt", "iol"], gold, "R-1"),
        # empty prediction on a one-step gold: EM 0, F1 0, ED 1, GM 0 (ends at the start)
        CorpusItem.from_behaviors(branching, "O-1", [], ["oor"], "C-1"),
    ]
    assert [it.is_valid for it in items] == [True, True, False, True]
    s = score_corpus(items)
    assert s.n == 4
    assert s.em == pytest.approx(25.0)
    assert s.f1 == pytest.approx(100 * (1 + 0.4 + 2 / 3 + 0) / 4)
    assert s.ed == pytest.approx((0 + 2 + 1 + 1) / 4)
    assert s.gm == pytest.approx(25.0)
    assert s.invalid == pytest.approx(25.0)
    assert s.by_length == [{"length": 1, "n": 1, "em": 0.0},
                           {"length": 3, "n": 3, "em": pytest.approx(100 / 3)}]
    # position 0: gold oor in all four; correct in the first three. position 1: lt in three
    # golds, correct once. position 2: iol in three golds, correct twice (items 1 and 3).
    assert s.by_position == [
        {"position": 0, "n": 4, "accuracy": 75.0},
        {"position": 1, "n": 3, "accuracy": pytest.approx(100 / 3)},
        {"position": 2, "n": 3, "accuracy": pytest.approx(200 / 3)},
    ]
    assert {"gold": "lt", "pred": "rt", "count": 1} in s.confusions
    assert s.missed["oor"] == 1  # the empty prediction missed it
    json.dumps(s.to_dict())


def test_score_corpus_gm_zero_for_invalid_even_when_goal_set_claims_gold() -> None:
    item = CorpusItem(("oor",), ("oor",), frozenset({"C-1"}), "C-1", valid=False)
    s = score_corpus([item])
    assert s.gm == 0.0 and s.invalid == 100.0 and s.em == 100.0


def test_edge_pointing_prediction_gets_goal_from_its_path() -> None:
    item = CorpusItem(("oor", "ior"), ("oor", "ior"), frozenset({"O-2"}), "O-2", valid=True)
    assert score_corpus([item]).gm == 100.0


def test_confusions_are_ranked_by_count() -> None:
    items = [CorpusItem(("lt",), ("rt",), frozenset({"x"}), "y") for _ in range(2)]
    items.append(CorpusItem(("cf",), ("chs",), frozenset({"x"}), "y"))
    s = score_corpus(items, top_confusions=1)
    assert s.confusions == [{"gold": "rt", "pred": "lt", "count": 2}]


def test_empty_corpus_is_an_error() -> None:
    with pytest.raises(MetricsError, match="empty corpus"):
        score_corpus([])


def test_cf_count_errors_are_told_apart_from_other_errors() -> None:
    assert only_cf_counts_differ(("oor", "cf", "cf", "iol"), ("oor", "cf", "iol"))
    assert not only_cf_counts_differ(("oor", "iol"), ("oor", "cf", "iol"))  # run missing
    assert not only_cf_counts_differ(("oor", "cf", "ior"), ("oor", "cf", "cf", "iol"))
    assert not only_cf_counts_differ((), ())
    assert only_cf_counts_differ(("cf",), ("cf", "cf"))
    rows = [CorpusItem(("oor", "cf", "iol"), ("oor", "cf", "cf", "iol"), frozenset({"O-2"}), "O-2"),
            CorpusItem(("oor", "iol"), ("oor", "cf", "iol"), frozenset({"O-2"}), "O-2"),
            CorpusItem(("oor", "cf"), ("oor", "cf"), frozenset({"C-1"}), "C-1"),
            CorpusItem((), ("ool", "cf", "cf"), frozenset(), "C-1", valid=False)]
    assert score_corpus(rows).cf_counts_only == 25.0  # 1 of 4


def test_cf_run_pairs_line_up_the_runs_of_plans_that_differ_only_in_counts() -> None:
    assert cf_run_pairs(("oor", "cf", "cf", "lt", "cf", "iol"),
                        ("oor", "cf", "lt", "cf", "cf", "cf", "iol")) == [(1, 2), (3, 1)]
    assert cf_run_pairs(("oor", "iol"), ("oor", "iol")) == []  # no runs: nothing to count
    assert cf_run_pairs(("oor", "cf", "ior"), ("oor", "cf", "iol")) is None
    assert cf_run_pairs(("cf", "oor"), ("oor",)) is None
    assert cf_run_pairs((), ()) == []


def test_cf_run_summary_shares_and_exact_share_by_gold_length() -> None:
    summary = cf_run_summary([(1, 1), (1, 2), (2, 1), (2, 2), (2, 2), (5, 3)])
    assert summary["runs"] == 6
    assert summary["exact"] == pytest.approx(50.0)  # 3 of 6
    assert summary["short"] == pytest.approx(100 * 2 / 6) and summary["long"] == pytest.approx(
        100 / 6)
    assert summary["by_gold"] == [{"length": 1, "n": 2, "exact": 50.0},
                                  {"length": 2, "n": 3, "exact": pytest.approx(200 / 3)},
                                  {"length": 5, "n": 1, "exact": 0.0}]


def test_score_corpus_counts_the_runs_of_exact_and_count_only_plans() -> None:
    rows = [CorpusItem(("oor", "cf", "iol"), ("oor", "cf", "cf", "iol"), frozenset({"O-2"}), "O-2"),
            CorpusItem(("ool", "cf", "ior"), ("ool", "cf", "ior"), frozenset({"O-3"}), "O-3"),
            CorpusItem(("oor", "iol"), ("oor", "cf", "iol"), frozenset({"O-2"}), "O-2")]
    runs = score_corpus(rows).cf_runs
    assert (runs["runs"], runs["exact"], runs["short"], runs["long"]) == (2, 50.0, 50.0, 0.0)
