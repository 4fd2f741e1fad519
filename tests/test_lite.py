"""The NumPy engine (app.lite): same plans as the torch translator, no torch import."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from translator_fixture import (
    fixture_data,
    fixture_map,
    same_plans,
    save_tiny,
    write_fixture_dataset,
)
from typer.testing import CliRunner

from app.cli import app as cli
from app.data.dataset import DEFAULT_DATA_DIR, load_split
from app.graph.behavioral import Step
from app.graph.behaviors import NEG_INF
from app.lite.torchfile import TorchFileError, read_state_dict
from app.lite.translator import LiteTranslator, LiteUnsupported
from app.maps.schema import NavMap
from app.translator.api import Translator
from app.translator.decoding.constraints import NEG_INF as TORCH_NEG_INF
from app.translator.errors import EmptyInstruction, ModelStoreError, UnknownStart
from app.translator.models.mapkeys import map_key
from app.translator.models.routes import driven_counts, route_key, run_pairs
from app.translator.plans import PlanRequest
from app.translator.store.files import CONTENT_FILES, sha256

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MODEL = ROOT / "model_store" / "default"
needs_data = pytest.mark.skipif(not (DEFAULT_DATA_DIR / "dev.instruction").exists(),
                                reason=f"dataset not found at {DEFAULT_DATA_DIR}")


# --- the weights reader -------------------------------------------------------------


def test_torchfile_reads_what_torch_saved() -> None:
    x = torch.arange(12.0).reshape(3, 4)
    state = {"t": x.t(), "row": x[1], "half": x.half(), "long": torch.arange(5),
             "int": torch.tensor([1, -2], dtype=torch.int32), "flag": torch.tensor([True, False]),
             "scalar": torch.tensor(2.5)}
    buf = io.BytesIO()
    torch.save(state, buf)
    got = read_state_dict(buf.getvalue())
    assert set(got) == set(state)
    for name, tensor in state.items():
        assert got[name].dtype == tensor.numpy().dtype, name
        np.testing.assert_array_equal(got[name], tensor.numpy())


def test_torchfile_refuses_what_is_not_a_state_dict() -> None:
    with pytest.raises(TorchFileError, match="not a torch state-dict file"):
        read_state_dict(b"not a zip archive")
    buf = io.BytesIO()
    torch.save({"w": torch.zeros(2), "extra": [1, 2]}, buf)
    with pytest.raises(TorchFileError, match="dict of tensors"):
        read_state_dict(buf.getvalue())
    buf = io.BytesIO()
    torch.save(torch.nn.Linear(2, 2), buf)  # a pickled module, not a state dict
    with pytest.raises(TorchFileError, match="unexpected object"):
        read_state_dict(buf.getvalue())


def test_both_engines_mask_with_one_constant() -> None:
    assert NEG_INF == TORCH_NEG_INF


# --- the same plans as the torch translator -------------------------------------------


@pytest.mark.parametrize("row,changes", [
    ("edge-pointer", {}),  # cf runs, map memory
    ("edge-pointer", {"cf_runs": False}),  # one token per edge
    ("edge-pointer-routes", {}),  # route memory
    ("edge-pointer-routes", {"count_attention": True}),  # the run count's own attention
])
def test_tiny_models_plan_alike_in_both_engines(tmp_path: Path, row: str,
                                                changes: dict[str, object]) -> None:
    folder = save_tiny(tmp_path, row, **changes)
    lite, ref = LiteTranslator.load(folder), Translator.load(folder)
    examples, maps = fixture_data()
    for ex in examples:
        for beam in (1, 3):
            same_plans(lite.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam),
                  ref.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=beam))


@needs_data
def test_the_default_model_plans_dev_alike_in_both_engines() -> None:
    lite, ref = LiteTranslator.load(DEFAULT_MODEL), Translator.load(DEFAULT_MODEL)
    examples, maps = load_split(DEFAULT_DATA_DIR, "dev")
    for ex in examples[:: len(examples) // 40]:
        same_plans(lite.plan(maps[ex.map_id], ex.start, ex.instruction),
              ref.plan(maps[ex.map_id], ex.start, ex.instruction))
    for ex in examples[1:: len(examples) // 8]:
        same_plans(lite.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=4),
              ref.plan(maps[ex.map_id], ex.start, ex.instruction, beam_size=4))


@needs_data
def test_on_a_map_it_has_not_seen_both_engines_plan_without_memory() -> None:
    lite, ref = LiteTranslator.load(DEFAULT_MODEL), Translator.load(DEFAULT_MODEL)
    examples, maps = load_split(DEFAULT_DATA_DIR, "dev")
    ex = examples[0]
    doc = maps[ex.map_id].model_dump(mode="json")
    doc["id"] = "edited"
    doc["edges"].append({"source": ex.start, "behavior": "oio", "target": ex.start})
    edited = NavMap.model_validate(doc)  # a new structure: neither memory knows it
    graph = lite.featurizer.graph(edited)
    assert not lite.net.keeps_memory(graph)
    assert not lite.net.known(graph, lite.featurizer.encoding(graph, ex.start), ex.start).any()
    same_plans(lite.plan(edited, ex.start, ex.instruction),
               ref.plan(edited, ex.start, ex.instruction))


@needs_data
def test_both_engines_read_a_new_maps_driven_routes_alike() -> None:
    lite, ref = LiteTranslator.load(DEFAULT_MODEL), Translator.load(DEFAULT_MODEL)
    examples, maps = load_split(DEFAULT_DATA_DIR, "dev")
    ex = examples[0]
    doc = maps[ex.map_id].model_dump(mode="json", exclude_none=True)
    doc["id"] = "edited"
    doc["edges"].append({"source": ex.start, "behavior": "oio", "target": ex.start})
    doc["routes"] = [{"plan": " ".join([e.start, *(f"{s.behavior} {s.target}" for s in e.plan)])}
                     for e in examples if e.map_id == ex.map_id]
    driven = NavMap.model_validate(doc)
    graph = lite.featurizer.graph(driven)
    assert lite.net.known(graph, lite.featurizer.encoding(graph, ex.start), ex.start).any()
    counts = driven_counts(graph, map_key(graph))
    fixed = 0
    for other in [e for e in examples if e.map_id == ex.map_id][:6]:
        a, b = (t.plan(driven, other.start, other.instruction) for t in (lite, ref))
        same_plans(a, b)
        steps = [Step(beh, node) for beh, node in zip(a.behaviors, a.path[1:], strict=True)]
        corridors = {e.source for e in driven.edges if e.behavior == "cf" and e.source == e.target}
        for entry, exit_, run in run_pairs(other.start, steps, corridors=corridors):
            key = route_key(map_key(graph), entry, exit_)
            if key in counts:  # a count the routes fix is the count the plan takes
                assert run == counts[key]
                fixed += 1
    assert fixed > 0


# --- errors ----------------------------------------------------------------------------


def test_bad_requests_get_the_translator_errors(tmp_path: Path) -> None:
    lite = LiteTranslator.load(save_tiny(tmp_path, "edge-pointer"))
    with pytest.raises(UnknownStart, match="X-9"):
        lite.plan(fixture_map(), "X-9", "go left")
    with pytest.raises(EmptyInstruction):
        lite.plan(fixture_map(), "O-1", "  ")
    with pytest.raises(ValueError, match="beam_size"):
        lite.plan(fixture_map(), "O-1", "go left", beam_size=0)


def test_both_engines_name_the_bad_request_of_a_batch(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "edge-pointer")
    good = PlanRequest(fixture_map(), "O-1", "go left")
    batch = [good, PlanRequest(fixture_map(), "O-1", "go left", beam_size=99), good]
    for engine in (LiteTranslator.load(folder), Translator.load(folder)):
        with pytest.raises(ValueError, match=r"^request 1: beam_size must be 1\.\.16, got 99$"):
            engine.plan_batch(batch)
        with pytest.raises(EmptyInstruction, match="^request 2: the instruction is empty$"):
            engine.plan_batch([good, good, PlanRequest(fixture_map(), "O-1", "")])


@pytest.mark.parametrize("edges", [
    [],  # no triplets at all
    [{"source": "C-1", "behavior": "cf", "target": "C-1"}],  # none leaves the start
])
def test_maps_with_nothing_to_take_plan_empty_in_both_engines(tmp_path: Path,
                                                              edges: list[object]) -> None:
    folder = save_tiny(tmp_path, "edge-pointer-routes")
    lite, ref = LiteTranslator.load(folder), Translator.load(folder)
    navmap = NavMap.model_validate({"id": "bare", "edges": edges, "nodes": [
        {"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"}]})
    for beam in (1, 2):
        a = lite.plan(navmap, "O-1", "exit the office", beam_size=beam)
        same_plans(a, ref.plan(navmap, "O-1", "exit the office", beam_size=beam))
        assert a.behaviors == [] and a.path == ["O-1"]


def test_behavior_decoders_are_refused_by_name(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "ours-mask")
    with pytest.raises(LiteUnsupported, match="'behavior' decoder"):
        LiteTranslator.load(folder)


def _rewrite(folder: Path, name: str, data: bytes) -> None:
    (folder / name).write_bytes(data)
    sums = "".join(f"{sha256((folder / f).read_bytes())}  {f}\n" for f in CONTENT_FILES)
    (folder / "SHA256SUMS").write_text(sums, encoding="utf-8")


def test_corrupted_or_mismatched_weights_are_store_errors(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "edge-pointer-routes")
    weights = (folder / "weights.pt").read_bytes()
    (folder / "weights.pt").write_bytes(weights[:-10] + b"0123456789")
    with pytest.raises(ModelStoreError, match="corrupted"):
        LiteTranslator.load(folder)
    state = torch.load(io.BytesIO(weights), weights_only=True)
    del state["run_k.weight"]
    buf = io.BytesIO()
    torch.save(state, buf)
    _rewrite(folder, "weights.pt", buf.getvalue())
    with pytest.raises(ModelStoreError, match="lacks the weights run_k.weight"):
        LiteTranslator.load(folder)
    _rewrite(folder, "weights.pt", b"garbage")
    with pytest.raises(ModelStoreError, match="not a torch state-dict file"):
        LiteTranslator.load(folder)


# --- the command line ---------------------------------------------------------------------


def _plan_args(model: Path, map_file: Path, *extra: str) -> list[str]:
    return ["plan", "--model", str(model), "--map", str(map_file), "--start", "O-1", *extra,
            "go out right and take the second office on the left"]


def test_plan_command_prints_the_same_in_both_engines(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "edge-pointer")
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps(fixture_map().model_dump(mode="json")), encoding="utf-8")
    runner = CliRunner()
    outputs = []
    for engine in ("numpy", "torch"):
        result = runner.invoke(cli, _plan_args(folder, map_file, "--engine", engine))
        assert result.exit_code == 0, result.output
        outputs.append(result.output)
    assert outputs[0] == outputs[1] and outputs[0].startswith("plan: ")
    lines = outputs[0].splitlines()
    steps = [line for line in lines if line.lstrip().split(".")[0].isdigit()]
    assert steps and len([line for line in lines if line.startswith("      chose  ")]) == len(steps)


def test_plan_command_falls_back_to_torch_for_behavior_decoders(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "ours-mask")
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps(fixture_map().model_dump(mode="json")), encoding="utf-8")
    runner = CliRunner()
    assert runner.invoke(cli, _plan_args(folder, map_file)).exit_code == 0
    refused = runner.invoke(cli, _plan_args(folder, map_file, "--engine", "numpy"))
    assert refused.exit_code == 1 and "edge-pointer models only" in refused.output
    wrong = runner.invoke(cli, _plan_args(folder, map_file, "--engine", "jax"))
    assert wrong.exit_code == 2 and "--engine takes" in wrong.output


def test_planning_with_the_default_model_never_imports_torch() -> None:
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from app.cli import app\n"
        f"r = CliRunner().invoke(app, ['plan', '--model', {str(DEFAULT_MODEL)!r}, '--map', "
        f"{str(ROOT / 'maps' / 'office-floor.json')!r}, '--start', 'O-1', 'exit and turn left'])\n"
        "assert r.exit_code == 0, r.output\n"
        "print('torch' in sys.modules, r.output.splitlines()[0])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout
    assert out.startswith("False plan: "), out


def test_evaluate_command_scores_alike_in_both_engines(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "edge-pointer-routes")
    data = write_fixture_dataset(tmp_path / "data")
    runner = CliRunner()
    outputs = []
    for engine in ("numpy", "torch"):
        result = runner.invoke(cli, ["evaluate", "--model", str(folder), "--data", str(data),
                                     "--split", "dev", "--engine", engine, "--beam", "2"])
        assert result.exit_code == 0, result.output
        outputs.append(result.output)
    assert outputs[0] == outputs[1] and "EM " in outputs[0]


def test_choices_put_mass_only_on_edges_leaving_the_current_node() -> None:
    from app.maps.validate import load_map

    navmap = load_map(ROOT / "maps" / "office-floor.json")
    lite = LiteTranslator.load(DEFAULT_MODEL)
    result = lite.plan(navmap, "O-1", "go out of the office, turn left and enter the second "
                       "room on the right", beam_size=3)
    for plan in (result, *result.alternatives):
        assert len(plan.choices) == len(plan.behaviors) + 1  # one row per step, and stop
        for node, row in zip(plan.path, plan.choices, strict=True):
            taken = [t for t, p in zip(plan.triplets, row, strict=True) if p > 1e-6]
            assert all(t.split()[0] == node for t in taken)  # the rest is stop's
            assert sum(row) <= 1 + 1e-6
        for i, behavior in enumerate(plan.behaviors):  # each edge taken had some mass
            if behavior != "cf":  # a run's mass is on the edge that ends it
                step = plan.triplets.index(f"{plan.path[i]} {behavior} {plan.path[i + 1]}")
                assert plan.choices[i][step] > 1e-6
