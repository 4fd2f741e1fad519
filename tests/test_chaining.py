"""Chained examples: two routes joined where one ends and the next starts, seeded, bounded."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from translator_fixture import TINY_TRAIN, fixture_data, fixture_examples, fixture_map, small

from app.data.chaining import CHAINED_SPLIT, chain_examples
from app.graph.behavioral import BehavioralGraph
from app.translator.config import ConfigError, TrainConfig
from app.translator.training.train import train_run

# The fixture's 8 examples make 11 pairs where the second starts in the room the first ends.
PAIRS = 11


def test_every_chained_example_joins_two_routes_and_executes() -> None:
    examples, graph = fixture_examples(), BehavioralGraph(fixture_map())
    chained = chain_examples(examples, 100, seed=0)
    assert len(chained) == PAIRS
    texts = {ex.instruction for ex in examples}
    for c in chained:
        firsts = [a for a in examples if c.instruction.startswith(a.instruction)
                  and c.plan[:len(a.plan)] == a.plan and a.start == c.start]
        assert firsts, c
        a = firsts[0]
        rest = c.instruction[len(a.instruction) + 1:]
        assert rest in texts
        b = next(b for b in examples if b.instruction == rest)
        assert b.start == a.goal and c.plan == a.plan + b.plan
        assert graph.execute(c.start, c.plan)[-1] == b.goal
        assert c.split == CHAINED_SPLIT
    assert len({(c.start, c.instruction) for c in chained}) == PAIRS  # no pair twice


def test_the_draw_is_seeded_and_bounded_by_count() -> None:
    examples = fixture_examples()
    assert chain_examples(examples, 5, seed=3) == chain_examples(examples, 5, seed=3)
    assert len(chain_examples(examples, 5, seed=3)) == 5
    draws = {tuple(c.instruction for c in chain_examples(examples, 5, seed=s)) for s in range(6)}
    assert len(draws) > 1
    assert chain_examples(examples, 0, seed=0) == []
    with pytest.raises(ValueError, match="count must be 0 or more"):
        chain_examples(examples, -1, seed=0)


def test_pairs_longer_than_max_words_are_left_out() -> None:
    examples = fixture_examples()
    limit = 29
    kept = chain_examples(examples, 100, seed=0, max_words=limit)
    assert 0 < len(kept) < PAIRS
    assert all(len(c.instruction.split()) <= limit for c in kept)


def test_examples_of_other_maps_do_not_chain() -> None:
    examples = fixture_examples()
    moved = [replace(ex, map_id="elsewhere") if i % 2 else ex for i, ex in enumerate(examples)]
    for c in chain_examples(moved, 100, seed=0):
        parts = [ex for ex in moved if c.instruction.startswith(ex.instruction)]
        assert all(ex.map_id == c.map_id for ex in parts)
    assert len(chain_examples(moved, 100, seed=0)) < PAIRS


def test_train_config_refuses_a_negative_count() -> None:
    with pytest.raises(ConfigError, match="chained must be >= 0"):
        TrainConfig(chained=-2)


def test_a_run_trains_on_the_chained_examples_too(tmp_path: Path) -> None:
    data = fixture_data()
    tc = replace(TINY_TRAIN, max_epochs=1, min_epochs=1, chained=4)
    train_run(tmp_path / "run", small("edge-pointer"), tc, data, data, progress=False)
    done = json.loads((tmp_path / "run" / "done.json").read_text())
    assert done["info"]["truncation"]["train"]["items"] == len(data[0]) + 4
    assert done["info"]["truncation"]["dev"]["items"] == len(data[0])
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["train"]["chained"] == 4
