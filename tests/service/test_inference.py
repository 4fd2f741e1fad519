"""The two inference modes: a thread pool, and micro-batches through plan_batch."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path
from typing import Any

import pytest

from app.errors import UnknownStart
from app.maps.schema import NavMap
from app.service.catalog import MapRecord
from app.service.inference import (
    ModelInfo,
    ModelNotFound,
    Planner,
    resolve_fine_model_dir,
    resolve_model_dir,
)
from service.doubles import FirstValidPlannerDouble
from service.helpers import floor

RECORD = MapRecord(NavMap.model_validate(floor()), "etag", True, "place-level")
STARTS = ["O-1", "O-2", "K-1", "C-2"]


def planner(double: FirstValidPlannerDouble, mode: str, workers: int = 1) -> Planner:
    info = ModelInfo(double.name, double.version, "/nowhere")
    return Planner(double, info, mode=mode, workers=workers, max_batch=8)  # type: ignore[arg-type]


async def _many(p: Planner, starts: list[str]) -> list[Any]:
    return await asyncio.gather(*(p.plan(RECORD, s, "go") for s in starts),
                                return_exceptions=True)


@pytest.mark.parametrize("mode", ["threads", "batch"])
def test_each_request_gets_its_own_result(mode: str) -> None:
    double = FirstValidPlannerDouble(delay_s=0.01)
    p = planner(double, mode)
    starts = STARTS * 5
    results = asyncio.run(_many(p, starts))
    p.close()
    assert [r.path[0] for r in results] == starts


def test_batch_mode_groups_requests_that_wait() -> None:
    double = FirstValidPlannerDouble(delay_s=0.02)
    p = planner(double, "batch", workers=1)
    asyncio.run(_many(p, STARTS * 5))
    p.close()
    # The first request runs alone; the rest queue behind it and go in batches of <= 8.
    assert sum(double.batch_sizes) + 1 == 20 and max(double.batch_sizes) == 8
    assert p.batches_run < 20


def test_thread_mode_runs_plans_side_by_side() -> None:
    double = FirstValidPlannerDouble(delay_s=0.1)
    p = planner(double, "threads", workers=4)
    t0 = time.perf_counter()
    asyncio.run(_many(p, STARTS))
    elapsed = time.perf_counter() - t0
    p.close()
    assert double.batch_sizes == [] and elapsed < 0.35  # 4 x 0.1 s would be 0.4 s in a row


def test_a_failing_item_does_not_fail_its_batch() -> None:
    class FailsOnK(FirstValidPlannerDouble):
        def plan(self, navmap: NavMap, start: str, instruction: str, *,
                 beam_size: int = 1) -> Any:
            if start == "K-1":
                raise ValueError("cannot plan from K-1")
            return super().plan(navmap, start, instruction, beam_size=beam_size)

    double = FailsOnK(delay_s=0.01)
    p = planner(double, "batch")
    results = asyncio.run(_many(p, STARTS * 3))
    p.close()
    for start, r in zip(STARTS * 3, results, strict=True):
        if start == "K-1":
            assert isinstance(r, ValueError)
        else:
            assert r.path[0] == start


def test_unknown_start_never_reaches_the_translator() -> None:
    double = FirstValidPlannerDouble()
    p = planner(double, "batch")
    (err,) = asyncio.run(_many(p, ["X-9"]))
    p.close()
    assert isinstance(err, UnknownStart) and double.calls == 0
    assert str(err) == "start node 'X-9' is not in map 'test-floor'"


def test_model_dir_resolution(tmp_path: Path) -> None:
    store = tmp_path / "store"
    (store / "v1").mkdir(parents=True)
    with pytest.raises(ModelNotFound, match="default is missing"):
        resolve_model_dir(None, store)
    (store / "default").write_text("v1\n")
    assert resolve_model_dir(None, store) == (store / "v1").resolve()
    (store / "default").write_text("v2\n")
    with pytest.raises(ModelNotFound, match="names 'v2'"):
        resolve_model_dir(None, store)
    with pytest.raises(ModelNotFound, match="does not exist"):
        resolve_model_dir(tmp_path / "nope", store)
    assert resolve_model_dir(store / "v1", store) == (store / "v1").resolve()
    (store / "default").write_text("v1\n")  # a pointer file given as the model folder
    assert resolve_model_dir(store / "default", store) == (store / "v1").resolve()




def test_fine_model_dir_resolution(tmp_path: Path) -> None:
    store = tmp_path / "store"
    (store / "fine-v1").mkdir(parents=True)
    assert resolve_fine_model_dir(None, store) is None  # no pointer: the default plans all
    (store / "default-fine").write_text("fine-v1\n")
    assert resolve_fine_model_dir(None, store) == (store / "fine-v1").resolve()
    assert resolve_fine_model_dir(store / "fine-v1", store) == (store / "fine-v1").resolve()
    (store / "default-fine").write_text("fine-v2\n")
    with pytest.raises(ModelNotFound, match="fine-grained maps: .*fine-v2"):
        resolve_fine_model_dir(None, store)
