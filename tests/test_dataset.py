"""The dataset reader: answers, fixtures written in the layout, and the real dataset."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from map_factory import fine_grained_doc, navmap, place_level_doc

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
    with pytest.raises(DatasetError, match=r"fix.answer line 2 \(map 'two-halls'\): step 1: "
                                           r"'sp' is not possible"):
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


def _fine_split(root: Path, answers: list[str], map_ids: list[str] | None = None) -> Path:
    """A split whose answers are in place notation, over the fine map of map_factory."""
    (root / "maps").mkdir(parents=True)
    doc = fine_grained_doc()
    (root / "maps" / "fine.json").write_text(json.dumps(doc), encoding="utf-8")
    ids = map_ids or ["fine"] * len(answers)
    for suffix, lines in (("instruction", ["go"] * len(answers)), ("answer", answers),
                          ("map", ids)):
        (root / f"dev.{suffix}").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return root


def test_place_answers_are_lifted_to_the_nodes_of_a_fine_map(tmp_path: Path) -> None:
    root = _fine_split(tmp_path, ["O-1 oor C-1 cf C-1 cf C-1 iol R-1"])
    (ex,), maps = load_split(root, "dev", maps_dir=root / "maps")
    assert [s.target for s in ex.plan] == ["C-1:0:E", "C-1:1:E", "C-1:2:E", "R-1"]
    assert ex.behaviors == ["oor", "cf", "cf", "iol"]
    out = tmp_path / "written"
    write_split(out, "dev", [ex], maps)  # .answer stays in place notation
    assert (out / "dev.answer").read_text().strip() == "O-1 oor C-1 cf C-1 cf C-1 iol R-1"


def test_a_gold_plan_that_does_not_execute_on_a_fine_map_names_file_and_line(
        tmp_path: Path) -> None:
    root = _fine_split(tmp_path, ["O-1 oor C-1 iol R-1", "O-1 oor C-1 cf C-1 cf C-2"])
    with pytest.raises(DatasetError, match=r"dev.answer line 1 \(map 'fine'\): .*'iol' is not "
                                           r"possible at C-1:0:E"):
        load_split(root, "dev", maps_dir=root / "maps")
    (root / "dev.answer").write_text("O-1 oor C-1\nO-1 oor C-1 cf C-1 cf C-2\n")
    with pytest.raises(DatasetError, match=r"line 2 .*reaches C-1:2:E in C-1, not 'C-2'"):
        load_split(root, "dev", maps_dir=root / "maps")


def test_a_missing_map_in_a_named_maps_folder_is_an_error(tmp_path: Path) -> None:
    root = _fine_split(tmp_path, ["O-1 oor C-1"], ["map404"])
    (root / "dev.graph").write_text("O-1 oor C-1\n")  # never a stand-in for a named folder
    with pytest.raises(DatasetError, match="map404"):
        load_split(root, "dev", maps_dir=root / "maps")


@needs_data
def test_every_gold_plan_executes_on_the_fine_maps() -> None:
    for split in ("train", "dev"):
        examples, maps = load_split(DEFAULT_DATA_DIR, split,
                                    maps_dir=DEFAULT_DATA_DIR / "maps-fine")
        graphs = {k: BehavioralGraph(m) for k, m in maps.items()}
        for ex in examples[::50]:
            path = graphs[ex.map_id].execute(ex.start, ex.plan)
            assert graphs[ex.map_id].fine and len(path) == len(ex.plan) + 1
