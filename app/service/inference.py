"""Running the translator for the service: loaded once, warmed up, off the event loop.

Two ways to run concurrent requests, chosen by ``Settings.inference``:

* ``threads``: each request is one ``translator.plan`` call on a thread pool.
* ``batch``: requests that arrive while a batch is running queue up and go
  together into one ``translator.plan_batch`` call (no timer: a lone request
  starts at once, so latency at concurrency 1 stays that of a single plan).

Every request, alone or in a batch, runs on the one translator. With
``Settings.engine = "onnx"`` (the default) an edge pointer's decoding stages run
in ONNX Runtime, exported from the torch module at load
(:mod:`app.translator.compiled`); ``torch`` runs them eagerly. Behavior decoders
always run eager torch.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from app.errors import ModelStoreError, ServiceError, UnknownStart
from app.maps.schema import NavMap
from app.service.catalog import MapRecord
from app.text.lexicon import lexicon
from app.translator.api import PlanJob, PlanResult, Translator
from app.translator.pair import TranslatorPair
from app.translator.store.files import read_model_folder
from app.translator.store.files import resolve_model_dir as stored_model_dir

__all__ = [
    "ModelInfo",
    "ModelNotFound",
    "ModelNotReady",
    "Planner",
    "TranslatorFactory",
    "load_translator",
    "resolve_model_dir",
]

TranslatorFactory = Callable[..., Any]  # (model dir[, fine_dir=]) -> a Translator or a pair
FINE_POINTER = "default-fine"  # in the model store: the folder for fine-grained maps
ENGINES = ("onnx", "torch")
WARMUP_INSTRUCTION = "go out of the room and turn left"  # any short sentence will do


class ModelNotFound(ModelStoreError, FileNotFoundError):
    """No model folder where the settings point."""


class ModelNotReady(ServiceError):
    """The translator is still loading, or failed to load."""


def resolve_model_dir(model_dir: Path | None, model_store: Path) -> Path:
    """``model_dir`` (a model folder, or a pointer file such as ``model_store/default``),
    or else the folder that ``<model_store>/default`` names."""
    target = model_dir if model_dir is not None else model_store / "default"
    if model_dir is None and not target.exists():
        raise ModelNotFound(f"{target} is missing: it names the default model folder")
    try:
        return stored_model_dir(target).resolve()
    except ModelStoreError as err:
        raise ModelNotFound(str(err)) from err


def resolve_fine_model_dir(fine_model_dir: Path | None, model_store: Path) -> Path | None:
    """The folder of the model for fine-grained maps: ``fine_model_dir``, else the one
    ``<model_store>/default-fine`` names if that file exists, else None (the default
    model plans on every map)."""
    pointer = model_store / FINE_POINTER
    if fine_model_dir is None and not pointer.exists():
        return None
    try:
        return stored_model_dir(fine_model_dir or pointer).resolve()
    except ModelStoreError as err:
        raise ModelNotFound(f"the model for fine-grained maps: {err}") from err


def load_translator(directory: Path, engine: str = "onnx", fine_dir: Path | None = None, *,
                    layout_twins: bool = True, named_goals: bool = True,
                    landmark_goals: bool = True) -> Translator | TranslatorPair:
    """The translator of ``directory`` (with the one of ``fine_dir`` for fine-grained
    maps, when given, which with ``layout_twins`` also plans place-level maps drawn to
    scale, :mod:`app.translator.pair`); ``engine`` onnx compiles an edge pointer's stages
    (a behavior decoder runs eager torch either way); ``named_goals`` holds plans to the
    room an instruction names (:mod:`app.translator.goals`); ``landmark_goals`` uses a
    folder's landmark goals, the maps' described routes and the landmarks they mark
    (:mod:`app.translator.landmark_goals`)."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, not {engine!r}")

    def one(folder: Path) -> Translator:
        edge = read_model_folder(folder).stored.model_config.decoder == "edge"
        return Translator.load(folder, compiled=engine == "onnx" and edge,
                               named_goals=named_goals, landmark_goals=landmark_goals)

    place = one(directory)
    return place if fine_dir is None else TranslatorPair(place, one(fine_dir),
                                                         layout_twins=layout_twins)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


@dataclass
class ModelInfo:
    """What ``GET /models`` shows about the loaded translator."""

    name: str
    version: str
    directory: str
    config: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    card: str = ""
    load_seconds: float = 0.0
    warmup_seconds: float = 0.0
    engine: str = "torch"  # what runs the decoding stages: "onnx" or "torch"
    fine_model: str = ""  # name@version of the model for fine-grained maps, if one
    fine: ModelInfo | None = None  # and what describes it, from its own folder

    @classmethod
    def describe(cls, translator: Translator | TranslatorPair, directory: Path,
                 fine_dir: Path | None = None) -> ModelInfo:
        """The translator of ``directory``; of a pair, the model for fine maps as well, from
        ``fine_dir``."""
        config = getattr(translator, "config", None)
        if not isinstance(config, dict):
            config = _read_json(directory / "config.json")
        metrics = _read_json(directory / "metrics.json")
        card = ""
        for name in ("card.md", "MODEL_CARD.md", "README.md"):
            if (directory / name).is_file():
                card = (directory / name).read_text(encoding="utf-8")
                break
        return cls(translator.name, translator.version, str(directory),
                   config if isinstance(config, dict) else {},
                   metrics if isinstance(metrics, dict) else {}, card,
                   engine=str(getattr(translator, "engine", "torch")),
                   fine_model=(f"{translator.fine.name}@{translator.fine.version}"
                               if isinstance(translator, TranslatorPair) else ""),
                   fine=cls.describe(translator.fine, fine_dir)
                   if isinstance(translator, TranslatorPair) and fine_dir is not None else None)

    @property
    def label(self) -> str:
        return f"{self.name}@{self.version}"


def warm_up(translator: Translator, navmap: NavMap) -> float:
    """Run one plan (and one batch) so that the first request pays no lazy set-up; load the
    English tables too, which only an instruction with an unseen word reads."""
    starts = [e.source for e in navmap.edges] or [navmap.nodes[0].id]
    t0 = time.perf_counter()
    lexicon()
    translator.plan(navmap, starts[0], WARMUP_INSTRUCTION)
    translator.plan_batch([PlanJob(navmap, s, WARMUP_INSTRUCTION) for s in starts[:2]])
    return time.perf_counter() - t0


class Planner:
    """Runs plans for the HTTP layer; ``await plan(...)`` never blocks the event loop."""

    def __init__(self, translator: Translator, info: ModelInfo, *, mode: str = "threads",
                 workers: int = 2, max_batch: int = 32):
        self.translator = translator
        self.info = info
        self.mode = mode
        self.max_batch = max_batch
        self._workers = workers
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="navplan-infer")
        self._queue: list[tuple[PlanJob, asyncio.Future[PlanResult]]] = []
        self._running = 0
        self.batches_run = 0  # how many plan_batch calls the batch mode made

    @staticmethod
    def check_start(record: MapRecord, start: str) -> None:
        if start not in record.node_ids:
            raise UnknownStart(start, record.id)

    async def plan(self, record: MapRecord, start: str, instruction: str, *,
                   beam_size: int = 1) -> PlanResult:
        self.check_start(record, start)
        job = PlanJob(record.map, start, instruction, beam_size)
        if self.mode == "batch":
            return await self._submit(job)
        loop = asyncio.get_running_loop()
        fn = partial(self.translator.plan, job.map, job.start, job.instruction,
                     beam_size=job.beam_size)
        return await loop.run_in_executor(self._pool, fn)

    async def _submit(self, job: PlanJob) -> PlanResult:
        fut: asyncio.Future[PlanResult] = asyncio.get_running_loop().create_future()
        self._queue.append((job, fut))
        self._dispatch()
        return await fut

    def _dispatch(self) -> None:
        while self._queue and self._running < self._workers:
            batch, self._queue = self._queue[: self.max_batch], self._queue[self.max_batch:]
            self._running += 1
            self.batches_run += 1
            loop = asyncio.get_running_loop()
            done = loop.run_in_executor(self._pool, self._run_batch, [j for j, _ in batch])
            done.add_done_callback(partial(self._deliver, batch))

    def _run_batch(self, jobs: Sequence[PlanJob]) -> list[PlanResult | BaseException]:
        if len(jobs) == 1:
            return self._run_one(jobs[0])
        try:
            results = list(self.translator.plan_batch(jobs))
            if len(results) == len(jobs):
                return list(results)
        except Exception:  # one bad item must not fail its neighbours: retry them alone
            pass
        return [r for job in jobs for r in self._run_one(job)]

    def _run_one(self, job: PlanJob) -> list[PlanResult | BaseException]:
        try:
            return [self.translator.plan(job.map, job.start, job.instruction,
                                         beam_size=job.beam_size)]
        except Exception as err:
            return [err]

    def _deliver(self, batch: list[tuple[PlanJob, asyncio.Future[PlanResult]]],
                 done: asyncio.Future[list[PlanResult | BaseException]]) -> None:
        self._running -= 1
        try:
            results: list[PlanResult | BaseException] = done.result()
        except BaseException as err:  # the pool itself failed
            results = [err] * len(batch)
        for (_, fut), res in zip(batch, results, strict=True):
            if fut.done():  # the client went away
                continue
            if isinstance(res, BaseException):
                fut.set_exception(res)
            else:
                fut.set_result(res)
        self._dispatch()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=False)
