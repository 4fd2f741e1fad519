"""A tiny hand-built dataset for the translator tests: made-up sentences on the two-hall map."""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from map_factory import place_level_doc

from app.data.dataset import Example, write_split
from app.experiments.rows import MODELS as ROWS
from app.experiments.table3 import Table3
from app.graph.behavioral import BehavioralGraph, Step
from app.maps.schema import NavMap
from app.translator.batch import Item
from app.translator.config import ModelConfig, TrainConfig
from app.translator.featurizer import Featurizer
from app.translator.models.interface import build_model
from app.translator.plans import PlanResult
from app.translator.store.files import OPTIONAL_FILES
from app.translator.store.folder import CONTENT_FILES, save_model

SMALL = dict(hidden=16, word_dim=8, graph_dim=8, dropout=0.0, max_decode_steps=8)
TINY_TRAIN = TrainConfig(batch_size=4, lr=1e-2, max_epochs=3, min_epochs=1, patience=2,
                         num_threads=1, eval_batch_size=8, ss_ramp_epochs=2)

PLANS = [
    ("exit to the left and enter the first office on your left",
     "O-1", [("ool", "C-1"), ("iol", "O-2")]),
    ("go out right, walk past the vase and take the second office on the left",
     "O-1", [("oor", "C-1"), ("cf", "C-1"), ("iol", "O-3")]),
    ("leave, turn left at the end and go into room 1 on the right",
     "O-1", [("oor", "C-1"), ("lt", "C-2"), ("ior", "R-1")]),
    ("step out of the kitchen to the right and enter room 1 on your right",
     "K-1", [("oor", "C-2"), ("ior", "R-1")]),
    ("leave the kitchen, go right, turn right and enter office 2 on the left",
     "K-1", [("oor", "C-2"), ("rt", "C-1"), ("iol", "O-2")]),
    ("from room 1 go out left, keep going, then enter the kitchen on the left",
     "R-1", [("ool", "C-2"), ("cf", "C-2"), ("iol", "K-1")]),
    ("exit office 2 to the right and turn into office 1 on the right",
     "O-2", [("oor", "C-1"), ("ior", "O-1")]),
    ("out of office 3 on the left, down the hall, left turn, room on the right",
     "O-3", [("ool", "C-1"), ("cf", "C-1"), ("lt", "C-2"), ("ior", "R-1")]),
]


def fixture_map() -> NavMap:
    return NavMap.model_validate(place_level_doc())


def fixture_examples(split: str = "train") -> list[Example]:
    navmap = fixture_map()
    graph = BehavioralGraph(navmap)
    out = []
    for i, (text, start, steps) in enumerate(PLANS):
        plan = tuple(Step(b, t) for b, t in steps)
        graph.execute(start, plan)
        out.append(Example(split, i, navmap.id, start, text, plan))
    return out


def fixture_data(split: str = "train") -> tuple[list[Example], dict[str, NavMap]]:
    navmap = fixture_map()
    return fixture_examples(split), {navmap.id: navmap}


def write_fixture_dataset(root: Path) -> Path:
    """train and dev splits of the fixture in the dataset layout (with maps/)."""
    examples, maps = fixture_data()
    write_split(root, "train", examples, maps)
    write_split(root, "dev", [replace(e, split="dev") for e in examples[:5]], maps)
    return root


def small(row: str = "ours-mask-ordered", **changes: object) -> ModelConfig:
    return replace(ROWS[row], **{**SMALL, **changes})  # type: ignore[arg-type]


def featurized(config: ModelConfig) -> tuple[Featurizer, list[Item]]:
    examples, maps = fixture_data()
    fz = Featurizer.build(examples, maps, ordered=config.ordered_triplets)
    return fz, fz.items(examples, maps)


def tiny_model(row: str, *, seed: int = 0, **changes: object) -> tuple[Any, Featurizer,
                                                                       ModelConfig]:
    """An untrained tiny model of ``row`` whose memories know the fixture map."""
    config = small(row, **changes)
    fz, _ = featurized(config)
    torch.manual_seed(seed)
    model = build_model(config, fz)
    if config.route_memory:
        model.learn_routes(*fixture_data())
    if config.decoder == "edge":  # the map memory knows the fixture map
        model._remember(torch.tensor([model.features.key(fz.graph(fixture_map()))]))
    return model, fz, config


def resum(folder: Path) -> None:
    """Rewrite a model folder's SHA256SUMS for its files as they are now (a test that edits
    a file on purpose, so that loading reaches the check after the checksums)."""
    lines = [f"{hashlib.sha256((folder / name).read_bytes()).hexdigest()}  {name}\n"
             for name in (*CONTENT_FILES, *OPTIONAL_FILES) if (folder / name).is_file()]
    (folder / "SHA256SUMS").write_text("".join(lines))


def save_tiny(tmp_path: Path, row: str, *, seed: int = 0, **changes: object) -> Path:
    """:func:`tiny_model` saved as a model folder ``tmp_path/<row>[-s<seed>]``."""
    model, fz, config = tiny_model(row, seed=seed, **changes)
    name = row if seed == 0 else f"{row}-s{seed}"
    return save_model(tmp_path / name, model, fz, config, TrainConfig(seed=seed), name=name)


def same_plans(a: PlanResult, b: PlanResult) -> None:
    """The two answers agree: plans exactly, numbers to float32 rounding."""
    assert (a.behaviors, a.path, a.goal, a.triplets) == (b.behaviors, b.path, b.goal, b.triplets)
    assert abs(a.score - b.score) < 1e-3
    assert a.decode_steps == b.decode_steps and a.warnings == b.warnings
    np.testing.assert_allclose(np.array(a.attention), np.array(b.attention), atol=1e-4)
    assert len(a.choices) == a.decode_steps and len(b.choices) == b.decode_steps
    np.testing.assert_allclose(np.array(a.choices), np.array(b.choices), atol=1e-4)
    assert [x.behaviors for x in a.alternatives] == [x.behaviors for x in b.alternatives]
    assert [len(x.choices) for x in a.alternatives] == [x.decode_steps for x in a.alternatives]
    assert [x.path for x in a.alternatives] == [x.path for x in b.alternatives]


def tiny_table3(tmp_path: Path, data: Path, rows: tuple[str, ...], *, max_epochs: int = 3
                ) -> Table3:
    """A Table 3 plan of tiny models on ``data``, one map held out, all under ``tmp_path``."""
    return Table3(data_dir=data, runs_dir=tmp_path / "runs", results=tmp_path / "docs" / "r.md",
                  store_dir=tmp_path / "store" / "table3", rows=rows, heldout_maps=1,
                  max_epochs=max_epochs,
                  train_config=replace(TINY_TRAIN, batch_size=16, patience=1),
                  model_changes=tuple(SMALL.items()))
