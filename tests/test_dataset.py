"""The dataset reader: answers, fixtures written in the layout, and the real dataset."""

from __future__ import annotations

from pathlib import Path

import pytest
from map_factory import navmap, place_level_doc

from app.data.dataset import (
    DEFAULT_DATA_DIR,
    DatasetError,
    Example,
    load_split,
    parse_answer,
    write_split,
)
from app.graph.behavioral import BehavioralGraph, Step
from app.maps.notation import format_triplets, map_from_triplets
from app.maps.validate import load_map

needs_data = pytest.mark.skipif(
    not (DEFAULT_DATA_DIR / "train.answer").exists(),
    reason=f"behavioral-navigation dataset not found at {DEFAULT_DATA_DIR}")


def test_parse_answer() -> None:
    start, plan = parse_answer("O-3 ool C-2 cf C-2 rt C-3 ior R-0")
    assert start == "O-3"
    assert plan == (Step("ool", "C-2"), Step("cf", "C-2"), Step("rt", "C-3"), Step("ior", "R-0"))
    assert parse_answer("O-3") == ("O-3", ())
    with pytest.raises(DatasetError, match="alternate"):
        parse_answer("O-3 ool")


def example(line: int, plan: tuple[Step, ...], start: str = "O-1") -> Example:
    return Example("fix", line, "two-halls", start, f"instruction {line}", plan)


def test_write_then_load_round_trips(tmp_path: Path) -> None:
    m = navmap(place_level_doc())
    exs = [example(0, (Step("oor", "C-1"), Step("lt", "C-2"), Step("ior", "R-1"))),
           example(1, (Step("oor", "C-1"), Step("iol", "O-3")))]
    write_split(tmp_path, "fix", exs, {"two-halls": m})
    loaded, maps = load_split(tmp_path, "fix")
    assert loaded == exs and set(maps) == {"two-halls"}
    assert loaded[0].behaviors == ["oor", "lt", "ior"] and loaded[0].goal == "R-1"
    assert format_triplets(maps["two-halls"]) == format_triplets(m)


def test_graph_lines_stand_in_for_missing_map_files(tmp_path: Path) -> None:
    m = navmap(place_level_doc())
    write_split(tmp_path, "fix", [example(0, (Step("oor", "C-1"),))], {"two-halls": m})
    (tmp_path / "maps" / "two-halls.json").unlink()
    _, maps = load_split(tmp_path, "fix")
    assert format_triplets(maps["two-halls"]) == format_triplets(m)


def test_verify_names_the_line_of_an_impossible_gold_plan(tmp_path: Path) -> None:
    m = navmap(place_level_doc())
    exs = [example(0, (Step("oor", "C-1"),)), example(1, (Step("oor", "C-1"), Step("sp", "C-2")))]
    write_split(tmp_path, "fix", exs, {"two-halls": m})
    with pytest.raises(DatasetError, match=r"fix.answer line 2: step 1: 'sp' is not possible"):
        load_split(tmp_path, "fix")
    loaded, _ = load_split(tmp_path, "fix", verify=False)
    assert len(loaded) == 2


def test_missing_or_uneven_files_are_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="cannot read"):
        load_split(tmp_path, "nothing")
    m = navmap(place_level_doc())
    write_split(tmp_path, "fix", [example(0, (Step("oor", "C-1"),))], {"two-halls": m})
    (tmp_path / "fix.map").write_text("two-halls\ntwo-halls\n")
    with pytest.raises(DatasetError, match="differ in length"):
        load_split(tmp_path, "fix")


@needs_data
@pytest.mark.parametrize(("split", "pairs", "n_maps"), [("train", 8094, 88), ("dev", 1011, 85)])
def test_every_example_loads_and_every_gold_plan_executes(split: str, pairs: int,
                                                          n_maps: int) -> None:
    examples, maps = load_split(DEFAULT_DATA_DIR, split, verify=True)
    assert len(examples) == pairs and len(maps) == n_maps
    graphs = {k: BehavioralGraph(v) for k, v in maps.items()}
    for ex in examples[:: max(1, len(examples) // 500)]:  # re-run a sample independently
        path = graphs[ex.map_id].execute(ex.start, ex.plan)
        assert path[-1] == ex.goal and ex.instruction
        assert ex.plan and all(s.behavior in graphs[ex.map_id].valid_behaviors(n)
                               for s, n in zip(ex.plan, path, strict=False))


@needs_data
def test_graph_lines_agree_with_the_json_maps() -> None:
    for split in ("train", "dev"):
        ids = (DEFAULT_DATA_DIR / f"{split}.map").read_text().split()
        lines = (DEFAULT_DATA_DIR / f"{split}.graph").read_text().splitlines()
        first = {}
        for map_id, line in zip(ids, lines, strict=True):
            first.setdefault(map_id, line)
        for map_id, line in first.items():
            from_json = load_map(DEFAULT_DATA_DIR / "maps" / f"{map_id}.json")
            assert format_triplets(map_from_triplets(map_id, line)) == \
                format_triplets(from_json), map_id
