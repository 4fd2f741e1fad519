"""Translator.load / plan / plan_batch: the contract the service relies on."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import torch
from translator_fixture import featurized, fixture_map, small

from app.translator.api import (
    EmptyInstruction,
    PlanJob,
    Translator,
    TranslatorInputError,
    UnknownStart,
)
from app.translator.config import TrainConfig
from app.translator.models.interface import build_model
from app.translator.store.folder import save_model

TEXT = "go out right, walk past the vase and take the second office on the left"


def _translator(tmp_path: Path, row: str = "ours-mask-ordered") -> Translator:
    config = small(row)
    fz, _ = featurized(config)
    torch.manual_seed(0)
    model = build_model(config, fz)
    save_model(tmp_path / row, model, fz, config, TrainConfig(), name=row)
    return Translator.load(tmp_path / row)


@pytest.fixture()
def translator(tmp_path: Path) -> Translator:
    return _translator(tmp_path)


def test_plan_result_is_consistent(translator: Translator) -> None:
    navmap = fixture_map()
    r = translator.plan(navmap, "O-1", TEXT, beam_size=3)
    assert translator.name == "ours-mask-ordered" and len(translator.version) == 12
    assert len(r.path) == len(r.behaviors) + 1 and r.path[0] == "O-1" and r.goal == r.path[-1]
    graph_path = translator.featurizer.graph(navmap).execute(
        "O-1", list(zip(r.behaviors, r.path[1:], strict=True)))
    assert graph_path == r.path  # the masked plan runs along the reported path
    assert r.triplets[0].startswith("O-1 ")  # ordered triplets: the start's first
    assert len(r.attention) == r.decode_steps >= len(r.behaviors)
    assert all(len(row) == len(r.triplets) for row in r.attention)
    assert all(abs(sum(row) - 1) < 1e-4 for row in r.attention)
    assert r.alternatives and all(a.score <= r.score for a in r.alternatives)


def test_plan_batch_equals_single_plans_and_uses_the_cache(translator: Translator) -> None:
    navmap = fixture_map()
    reqs = [PlanJob(navmap, "O-1", TEXT), PlanJob(navmap, "K-1", "leave, go right"),
            PlanJob(navmap, "O-1", TEXT, beam_size=2)]
    batch = translator.plan_batch(reqs)
    assert len(translator._graph_cache._data) == 2  # (map, start) pairs encoded once each
    singles = [translator.plan(r.map, r.start, r.instruction, beam_size=r.beam_size)
               for r in reqs]
    for a, b in zip(batch, singles, strict=True):
        assert a.behaviors == b.behaviors and a.path == b.path
        assert a.score == pytest.approx(b.score, abs=1e-4)


def test_typed_errors(translator: Translator) -> None:
    navmap = fixture_map()
    with pytest.raises(UnknownStart, match="'X-9'"):
        translator.plan(navmap, "X-9", TEXT)
    with pytest.raises(EmptyInstruction):
        translator.plan(navmap, "O-1", "   ")
    with pytest.raises(EmptyInstruction):
        translator.plan(navmap, "O-1", "... !!")
    with pytest.raises(TranslatorInputError, match="beam_size"):
        translator.plan(navmap, "O-1", TEXT, beam_size=0)


def test_truncation_warnings(translator: Translator) -> None:
    navmap = fixture_map()
    long_text = " ".join(["walk straight down the corridor"] * 40)  # 200 words
    r = translator.plan(navmap, "O-1", long_text)
    assert any("instruction truncated" in w for w in r.warnings)
    translator.featurizer.max_triplets = 5
    r = translator.plan(navmap, "O-1", TEXT)
    assert len(r.triplets) == 5 and any("truncated" in w and "triplets" in w
                                        for w in r.warnings)


def test_place_level_paths_get_a_warning(translator: Translator) -> None:
    navmap = fixture_map()
    results = [translator.plan(navmap, s, t) for s in ("O-1", "O-2", "K-1", "R-1")
               for t in (TEXT, "enter the office on the left")]
    for r in results:
        ambiguous = len(translator.featurizer.graph(navmap).paths(r.path[0], r.behaviors,
                                                                   limit=2)) > 1
        assert ambiguous == any("several node paths" in w for w in r.warnings)


def test_ablation_models_report_no_triplet_attention(tmp_path: Path) -> None:
    t = _translator(tmp_path, "ablation-mask")
    r = t.plan(fixture_map(), "O-1", TEXT)
    assert r.attention == [] and any("attends to the instruction" in w for w in r.warnings)


def test_concurrent_plans_equal_sequential(translator: Translator) -> None:
    navmap = fixture_map()
    jobs = [(s, t) for s in ("O-1", "K-1", "R-1") for t in (TEXT, "turn left and enter")] * 3
    sequential = [translator.plan(navmap, s, t).behaviors for s, t in jobs]
    with ThreadPoolExecutor(4) as pool:
        parallel = list(pool.map(lambda j: translator.plan(navmap, *j).behaviors, jobs))
    assert parallel == sequential


def test_the_graph_cache_keeps_within_its_byte_budget(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    navmap = fixture_map()
    reqs = [PlanJob(navmap, s, TEXT) for s in ("O-1", "K-1", "R-1")]
    roomy = _translator(tmp_path, "edge-pointer-routes")
    expected = roomy.plan_batch(reqs)
    one = roomy._graph_cache.nbytes // 3  # three starts of one map weigh alike
    assert len(roomy._graph_cache._data) == 3 and one > 0
    monkeypatch.setattr("app.translator.featurizer.GRAPH_CACHE_BYTES", 2 * one)
    tight = Translator.load(tmp_path / "edge-pointer-routes")
    got = [tight.plan(r.map, r.start, r.instruction) for r in reqs]
    assert len(tight._graph_cache._data) == 2 and tight._graph_cache.nbytes <= 2 * one
    assert [g.behaviors for g in got] == [e.behaviors for e in expected]


def test_a_large_batch_is_searched_a_few_rows_at_a_time(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    pointer = _translator(tmp_path, "edge-pointer-routes")
    navmap = fixture_map()
    jobs = [PlanJob(navmap, s, t) for s in ("O-1", "K-1", "R-1")
            for t in (TEXT, "turn left and enter")] + [PlanJob(navmap, "O-1", TEXT, beam_size=2)]
    whole = pointer.plan_batch(jobs)
    row_bytes = 4 * len(navmap.edges) * pointer.model.config.hidden  # one row's step tensor
    monkeypatch.setattr("app.translator.api.STEP_BYTES", 2 * row_bytes)
    sizes: list[tuple[int, int]] = []
    decode = pointer._decode
    monkeypatch.setattr(pointer, "_decode",
                        lambda batch, beam: sizes.append((batch.size, beam)) or decode(batch, beam))
    parts = pointer.plan_batch(jobs)
    assert sizes == [(2, 1), (2, 1), (2, 1), (1, 2)]  # two rows a search; a beam of 2, one
    for a, b in zip(parts, whole, strict=True):
        assert a.behaviors == b.behaviors and a.path == b.path
        assert a.score == pytest.approx(b.score, abs=1e-4)
