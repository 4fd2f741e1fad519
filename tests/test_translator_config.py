"""Configs, Table 3 presets, pretrained embeddings and the held-out split."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from translator_fixture import featurized, small

from app.data.dataset import Example, load_split, write_split
from app.experiments.table3 import ROW_ORDER, carve_heldout
from app.graph.behavioral import Step
from app.maps.schema import NavMap
from app.translator.config import (
    ROWS,
    ConfigError,
    ModelConfig,
    TrainConfig,
    row_averaged,
    row_config,
    row_embeddings,
    row_ensemble,
    row_runs,
    row_train_config,
)
from app.translator.training.train import load_embeddings


def test_rows_are_one_model_with_switches() -> None:
    assert list(ROWS) == ["baseline", "ablation", "ablation-mask", "ours-nomask", "ours-mask",
                          "ours-nomask-ordered", "ours-mask-ordered", "edge-pointer",
                          "edge-pointer-nomemory", "edge-pointer-routes",
                          "edge-pointer-wordpiece", "edge-pointer-countatt",
                          "edge-pointer-countloss",
                          "edge-pointer-averaged",
                          "edge-pointer-routes-averaged", "edge-pointer-ensemble"]
    paper = [c for name, c in ROWS.items() if not name.startswith("edge-pointer")]
    assert {c.decoder for c in paper} == {"behavior"}
    assert ROWS["edge-pointer"].decoder == "edge" and ROWS["edge-pointer"].cf_runs
    assert ROWS["edge-pointer-nomemory"].memory_dropout == 1.0
    assert ROWS["edge-pointer-routes"] == replace(ROWS["edge-pointer"], route_memory=True)
    assert ROWS["edge-pointer-wordpiece"] == ROWS["edge-pointer-routes"]  # only its vectors differ
    assert row_embeddings("edge-pointer-wordpiece") == "wordpiece"
    assert row_embeddings("edge-pointer-routes") is None
    assert ROWS["edge-pointer-countatt"] == replace(ROWS["edge-pointer-wordpiece"],
                                                    count_attention=True)
    assert row_embeddings("edge-pointer-countatt") == "wordpiece"
    assert ROWS["edge-pointer-averaged"] == ROWS["edge-pointer-wordpiece"]  # only its finish
    assert row_runs("edge-pointer-averaged") == "edge-pointer-wordpiece"
    assert row_averaged("edge-pointer-averaged") and not row_averaged("edge-pointer-wordpiece")
    assert ROWS["edge-pointer-ensemble"] == ROWS["edge-pointer-averaged"]  # its members'
    assert row_ensemble("edge-pointer-ensemble") == ("edge-pointer-averaged", (0, 1, 2))
    assert row_ensemble("edge-pointer-averaged") is None
    assert sorted(ROW_ORDER) == sorted(ROWS)  # table3 works through every row
    assert {(c.use_graph, c.mask, c.ordered_triplets, c.verify_dfs) for c in paper} == {
        (False, False, False, True), (False, False, False, False), (False, True, False, False),
        (True, False, False, False), (True, True, False, False), (True, False, True, False),
        (True, True, True, False)}
    assert TrainConfig().sampling_prob(5, ROWS["baseline"]) == 0.0
    assert TrainConfig().sampling_prob(5, ROWS["ablation"]) > 0.0
    with pytest.raises(ConfigError, match="unknown row 'best'"):
        row_config("best")
    assert row_train_config("edge-pointer", seed=2).batch_size == 64
    assert row_train_config("ours-mask", seed=2) == TrainConfig(seed=2, batch_size=64)


def test_config_round_trip_and_checks() -> None:
    tc = TrainConfig(seed=3)
    assert TrainConfig.from_dict(json.loads(json.dumps(tc.to_dict()))) == tc
    with pytest.raises(ConfigError, match="dropout"):
        ModelConfig(dropout=1.5)
    with pytest.raises(ConfigError, match="needs the graph"):
        ModelConfig(decoder="edge", use_graph=False)
    with pytest.raises(ConfigError, match="count_attention needs"):
        ModelConfig(decoder="edge", count_attention=True)  # no cf runs to count
    with pytest.raises(ConfigError, match="free_count_loss needs the route memory"):
        ModelConfig(decoder="edge", cf_runs=True, free_count_loss=1.0)
    with pytest.raises(ConfigError, match="batch_size"):
        TrainConfig(batch_size=0)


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
