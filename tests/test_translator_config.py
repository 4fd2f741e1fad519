"""Configs, Table 3 presets, pretrained embeddings and the held-out split."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import pytest
from translator_fixture import featurized, small

from app.data.dataset import Example, load_split, write_split
from app.experiments.rows import (
    GROUPS,
    MODELS,
    RETIRED,
    ROW_ORDER,
    ROWS,
    TABLE3,
    RetiredRow,
    Row,
    check_table,
    group,
    row,
)
from app.experiments.table3 import carve_heldout
from app.graph.behavioral import Step
from app.maps.schema import NavMap
from app.translator.config import RETIRED_FIELDS, ConfigError, ModelConfig, TrainConfig
from app.translator.training.train import load_embeddings

ROOT = Path(__file__).resolve().parents[1]


def test_rows_are_one_model_with_switches() -> None:
    assert list(ROWS) == ["baseline", "ablation", "ablation-mask", "ours-nomask", "ours-mask",
                          "ours-nomask-ordered", "ours-mask-ordered", "edge-pointer",
                          "edge-pointer-nomemory", "edge-pointer-routes",
                          "edge-pointer-wordpiece", "edge-pointer-averaged",
                          "edge-pointer-routes-averaged", "edge-pointer-fine",
                          "edge-pointer-fine-chained", "edge-pointer-fine-averaged",
                          "edge-pointer-ensemble"]
    paper = [r.model for r in ROWS.values() if r.paper]
    assert {c.decoder for c in paper} == {"behavior"} and len(paper) == 7
    assert all(not r.paper for name, r in ROWS.items() if name.startswith("edge-pointer"))
    assert MODELS["edge-pointer"].decoder == "edge" and MODELS["edge-pointer"].cf_runs
    assert MODELS["edge-pointer-nomemory"].memory_dropout == 1.0
    assert MODELS["edge-pointer-routes"] == replace(MODELS["edge-pointer"], route_memory=True)
    assert MODELS["edge-pointer-wordpiece"] == MODELS["edge-pointer-routes"]  # its vectors differ
    assert row("edge-pointer-wordpiece").embeddings == "wordpiece"
    assert row("edge-pointer-routes").embeddings is None
    averaged = row("edge-pointer-averaged")
    assert averaged.model == MODELS["edge-pointer-wordpiece"]  # only its finish differs
    assert (averaged.runs, averaged.averaged, averaged.embeddings) == (
        "edge-pointer-wordpiece", True, "wordpiece")
    assert not row("edge-pointer-wordpiece").averaged
    assert row("edge-pointer-wordpiece").runs == "edge-pointer-wordpiece"
    assert row("edge-pointer-ensemble").model == averaged.model  # its members'
    assert row("edge-pointer-ensemble").ensemble == ("edge-pointer-averaged", (0, 1, 2))
    assert averaged.ensemble is None
    assert {(c.use_graph, c.mask, c.ordered_triplets, c.verify_dfs) for c in paper} == {
        (False, False, False, True), (False, False, False, False), (False, True, False, False),
        (True, False, False, False), (True, True, False, False), (True, False, True, False),
        (True, True, True, False)}
    assert TrainConfig().sampling_prob(5, MODELS["baseline"]) == 0.0
    assert TrainConfig().sampling_prob(5, MODELS["ablation"]) > 0.0
    with pytest.raises(ConfigError, match="unknown row 'best'"):
        row("best")
    assert row("edge-pointer").train_config(seed=2).batch_size == 64
    assert row("ours-mask").train_config(seed=2) == TrainConfig(seed=2, batch_size=64)
    assert averaged.train_config() == row("edge-pointer-wordpiece").train_config()


def test_the_table_defines_each_row_once_and_the_rest_derives_from_it() -> None:
    assert [r.name for r in TABLE3] == [*ROWS][:11] + [*RETIRED] + [*ROWS][11:]  # report order
    assert sorted(ROW_ORDER) == sorted(ROWS)  # table3 works through every row
    assert ROW_ORDER[:2] == ("edge-pointer-wordpiece", "edge-pointer-averaged")
    assert ROW_ORDER[-1] == "edge-pointer-ensemble"  # it joins the runs of another row
    assert ROW_ORDER.index("ours-mask-ordered") < ROW_ORDER.index("baseline")
    assert group("fine") == (*group("paper"), "edge-pointer-fine", "edge-pointer-fine-chained",
                             "edge-pointer-fine-averaged")
    assert group("paper") == GROUPS["paper"]
    assert group("all") == tuple(n for n in ROWS if not n.startswith("edge-pointer-fine"))
    assert set(group("paper")) | set(group("navplan")) == set(group("all"))
    assert group("seeds-heldout") == (
        "baseline", "ablation", "ablation-mask", "ours-nomask", "ours-mask",
        "ours-nomask-ordered", "ours-mask-ordered", "edge-pointer", "edge-pointer-routes",
        "edge-pointer-wordpiece", "edge-pointer-averaged", "edge-pointer-routes-averaged")
    assert group("seeds-full") == (*group("paper"), "edge-pointer-wordpiece",
                                   "edge-pointer-averaged")
    with pytest.raises(ConfigError, match="unknown row group 'best'"):
        group("best")


def test_a_retired_row_is_refused_by_name() -> None:
    assert set(RETIRED) == {"edge-pointer-countatt", "edge-pointer-countloss"}
    assert not set(RETIRED) & set(ROWS)
    with pytest.raises(ConfigError, match="'edge-pointer-countatt' was tried and taken out"):
        row("edge-pointer-countatt")


def test_rows_that_do_not_fit_together_are_refused() -> None:
    base = ROWS["edge-pointer-routes"]
    with pytest.raises(ConfigError, match="named twice: edge-pointer-routes"):
        check_table((base, RetiredRow(base.name, "again")))
    with pytest.raises(ConfigError, match="reads the runs of a row not in the table"):
        check_table((replace(base, name="x", runs_of="nowhere"),))
    with pytest.raises(ConfigError, match="must train as edge-pointer-routes"):
        check_table((base, replace(base, name="x", runs_of=base.name, embeddings="wordpiece")))
    with pytest.raises(ConfigError, match="seed_kinds takes"):
        check_table((replace(base, seed_kinds=("dev",)),))
    check_table((base, replace(base, name="x", runs_of=base.name)))
    assert isinstance(base, Row)


def test_the_makefile_names_no_row() -> None:
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    named = sorted(n for n in [*ROWS, *RETIRED]
                   if re.search(rf"(?<![\w-]){re.escape(n)}(?![\w-])", makefile))
    assert named == ["edge-pointer-ensemble"]  # the default model, built by make ensemble
    assert "--group seeds-heldout" in makefile and "--group seeds-full" in makefile
    assert "--group seeds-fine" in makefile


def test_config_round_trip_and_checks() -> None:
    tc = TrainConfig(seed=3)
    assert TrainConfig.from_dict(json.loads(json.dumps(tc.to_dict()))) == tc
    with pytest.raises(ConfigError, match="dropout"):
        ModelConfig(dropout=1.5)
    with pytest.raises(ConfigError, match="needs the graph"):
        ModelConfig(decoder="edge", use_graph=False)
    with pytest.raises(ConfigError, match="batch_size"):
        TrainConfig(batch_size=0)


def test_a_retired_field_loads_only_at_its_off_value() -> None:
    saved = {**ModelConfig(decoder="edge", cf_runs=True).to_dict(),
             "count_attention": False, "free_count_loss": 0.0}
    assert ModelConfig.from_dict(saved) == ModelConfig(decoder="edge", cf_runs=True)
    assert not set(RETIRED_FIELDS) & set(ModelConfig().to_dict())
    for name, on in (("count_attention", True), ("free_count_loss", 1.0),
                     ("count_attention", 0), ("free_count_loss", False)):
        with pytest.raises(ConfigError, match=f"ModelConfig.{name} is {on!r}, but the option "
                                              "was retired"):
            ModelConfig.from_dict({**saved, name: on})
    with pytest.raises(ConfigError, match="unknown TrainConfig field"):
        TrainConfig.from_dict({"count_attention": False})  # retired from the model only


def test_every_committed_config_still_loads() -> None:
    """The model folders (and any local run records), also as written while the retired
    fields existed: each of them then held every field, the retired ones off."""
    paths = [*ROOT.glob("model_store/**/config.json"), *ROOT.glob("runs/**/run.json")]
    assert len(paths) >= 8
    off = {name: value for name, (value, _) in RETIRED_FIELDS.items()}
    for path in paths:
        doc = json.loads(path.read_text(encoding="utf-8"))
        mc = ModelConfig.from_dict(doc["model"])
        assert ModelConfig.from_dict({**doc["model"], **off}) == mc
        TrainConfig.from_dict(doc["train"])


def test_glove_file_feeds_the_word_embeddings(tmp_path: Path) -> None:
    config = small("ablation")
    fz, _ = featurized(config)
    vec = tmp_path / "tiny.txt"
    vec.write_text("left " + " ".join(["0.5"] * config.word_dim) + "\n"
                   "office " + " ".join(["-1"] * config.word_dim) + "\n")
    vectors, info = load_embeddings(str(vec), fz, config.word_dim, seed=0)
    assert vectors is not None and vectors.shape == (len(fz.words), config.word_dim)
    assert vectors[fz.words.id("left")].tolist() == [0.5] * config.word_dim
    assert 0 < info["embedding_coverage"] < 1
    assert load_embeddings(None, fz, config.word_dim, seed=0)[0] is None


def _two_map_data(root: Path) -> Path:
    from translator_fixture import fixture_examples, fixture_map
    base = fixture_map()
    maps: dict[str, NavMap] = {}
    examples: list[Example] = []
    for k in range(4):
        m = base.model_copy(update={"id": f"map{k}"})
        maps[m.id] = m
        examples += [replace(e, map_id=m.id, line=len(examples) + i)
                     for i, e in enumerate(fixture_examples())]
    write_split(root, "train", examples, maps)
    write_split(root, "dev", [replace(e, split="dev") for e in examples[::3]], maps)
    return root


def test_heldout_split_keeps_maps_apart(tmp_path: Path) -> None:
    data = _two_map_data(tmp_path / "data")
    held, splits = carve_heldout(data, tmp_path / "carved", count=1, seed=0)
    assert len(held) == 1
    train_maps = {e.map_id for e in splits["train"][0]}
    assert held[0] not in train_maps and held[0] not in {e.map_id for e in splits["dev"][0]}
    assert {e.map_id for e in splits["heldout"][0]} == set(held)
    full_train, _ = load_split(data, "train")
    full_dev, _ = load_split(data, "dev")
    assert len(splits["train"][0]) + len(splits["dev"][0]) + len(splits["heldout"][0]) == len(
        full_train) + len(full_dev)
    again, _ = carve_heldout(data, tmp_path / "carved", count=1, seed=0)
    assert again == held
    assert all(s.plan and isinstance(s.plan[0], Step) for s in splits["heldout"][0])
