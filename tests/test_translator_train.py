"""Training: seeded, resumable after an interruption (kill -9 included), cached when done."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from translator_fixture import TINY_TRAIN, fixture_data, small

from app.translator.training.train import RunMismatch, load_run, train_run

HERE = Path(__file__).resolve().parent


def _weights(folder: Path) -> dict[str, torch.Tensor]:
    return torch.load(folder / "checkpoint.pt", weights_only=False)["model"]


def test_resumed_run_equals_uninterrupted_run(tmp_path: Path) -> None:
    config, data = small(), fixture_data()
    tc = replace(TINY_TRAIN, max_epochs=3, patience=5)
    whole = train_run(tmp_path / "whole", config, tc, data, data, progress=False)
    part = train_run(tmp_path / "part", config, tc, data, data, progress=False,
                     max_epochs_this_sitting=1)
    assert len(part.history) == 1 and not (tmp_path / "part" / "done.json").exists()
    seen: list[int] = []
    rest = train_run(tmp_path / "part", config, tc, data, data, progress=False,
                     on_epoch=lambda r: seen.append(r["epoch"]))
    assert seen == [2, 3]
    assert [h["loss"] for h in rest.history] == [h["loss"] for h in whole.history]
    a, b = _weights(tmp_path / "whole"), _weights(tmp_path / "part")
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_run_still_training_loads_its_best_epoch_so_far_only_when_asked(
        tmp_path: Path) -> None:
    config, data = small(), fixture_data()
    tc = replace(TINY_TRAIN, max_epochs=4, patience=5)
    part = train_run(tmp_path, config, tc, data, data, progress=False,
                     max_epochs_this_sitting=2)
    with pytest.raises(RunMismatch, match="has not finished"):
        load_run(tmp_path)
    loaded = load_run(tmp_path, unfinished=True)
    assert [h["epoch"] for h in loaded.history] == [1, 2]
    assert loaded.best_epoch == part.best_epoch
    best = torch.load(tmp_path / "best.pt", weights_only=True)
    assert all(torch.equal(v, best[k]) for k, v in loaded.model.state_dict().items())


def test_finished_run_is_cached_and_other_settings_refused(tmp_path: Path) -> None:
    config, data = small("ablation-mask"), fixture_data()
    tc = replace(TINY_TRAIN, max_epochs=2)
    first = train_run(tmp_path / "r", config, tc, data, data, progress=False)
    assert not first.cached and first.wall_seconds > 0
    again = train_run(tmp_path / "r", config, tc, data, data, progress=False,
                      on_epoch=lambda r: pytest.fail("a finished run must not train again"))
    assert again.cached and again.best_epoch == first.best_epoch
    with pytest.raises(RunMismatch, match="other settings"):
        train_run(tmp_path / "r", config, replace(tc, lr=0.5), data, data, progress=False)
    # A run saved before a config field existed still matches when the field has its default.
    run_json = tmp_path / "r" / "run.json"
    doc = json.loads(run_json.read_text())
    del doc["model"]["route_memory"]
    run_json.write_text(json.dumps(doc))
    assert train_run(tmp_path / "r", config, tc, data, data, progress=False).cached
    with pytest.raises(RunMismatch, match="other settings"):
        train_run(tmp_path / "r", replace(config, dropout=0.1), tc, data, data, progress=False)



def test_an_unfinished_run_takes_another_cap_and_ends_as_a_run_with_that_cap(tmp_path: Path
                                                                            ) -> None:
    config, data = small(), fixture_data()
    tc = replace(TINY_TRAIN, max_epochs=4, patience=10)
    straight = train_run(tmp_path / "two", config, replace(tc, max_epochs=2), data, data,
                         progress=False)
    train_run(tmp_path / "cut", config, tc, data, data, progress=False,
              max_epochs_this_sitting=2)
    with pytest.raises(RunMismatch, match="trained 2 epochs, more than the new cap of 1"):
        train_run(tmp_path / "cut", config, replace(tc, max_epochs=1), data, data,
                  progress=False)
    cut = train_run(tmp_path / "cut", config, replace(tc, max_epochs=2), data, data,
                    progress=False, on_epoch=lambda r: pytest.fail("no epoch is left"))
    assert [h["loss"] for h in cut.history] == [h["loss"] for h in straight.history]
    assert json.loads((tmp_path / "cut" / "run.json").read_text())["train"]["max_epochs"] == 2
    # A finished run keeps its cap: another one is other settings.
    with pytest.raises(RunMismatch, match="other settings"):
        train_run(tmp_path / "cut", config, tc, data, data, progress=False)

SCRIPT = """
import sys
from dataclasses import replace
from translator_fixture import TINY_TRAIN, fixture_data, small
from app.translator.training.train import train_run
data = fixture_data()
train_run(sys.argv[1], small(), replace(TINY_TRAIN, max_epochs=500, patience=500), data, data,
          progress=False)
"""


@pytest.mark.skipif(os.name != "posix", reason="needs SIGKILL")
def test_kill_9_mid_run_then_rerun_continues(tmp_path: Path) -> None:
    run = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), str(HERE.parent)])}
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(run)], env=env)
    try:
        deadline = time.monotonic() + 60
        while not (run / "checkpoint.pt").exists():
            assert proc.poll() is None and time.monotonic() < deadline, "no checkpoint written"
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    done = torch.load(run / "checkpoint.pt", weights_only=False)["state"]["epoch"]
    assert done >= 1 and not (run / "done.json").exists()
    seen: list[int] = []
    data = fixture_data()
    train_run(run, small(), replace(TINY_TRAIN, max_epochs=500, patience=500), data, data,
              progress=False, max_epochs_this_sitting=1, on_epoch=lambda r: seen.append(r["epoch"]))
    assert seen == [done + 1]
