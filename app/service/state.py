"""What one running service holds, and how it starts and stops.

The map store opens at once; the translator loads (and warms up) on a
background thread, so ``/healthz`` answers while ``/readyz`` says 503 until
the model is in.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field

from app.maps.schema import NavMap
from app.service.catalog import MapCatalog, load_bundled
from app.service.inference import (
    ModelInfo,
    ModelNotReady,
    Planner,
    TranslatorFactory,
    load_single,
    load_translator,
    resolve_model_dir,
    warm_up,
)
from app.service.logging import get_logger
from app.service.metrics import ServiceMetrics
from app.service.settings import Settings
from app.service.store import SQLiteMapStore

__all__ = ["ServiceState"]

log = get_logger("service")

# Used for the warm-up pass when no map is bundled.
_WARMUP_MAP = NavMap.model_validate({
    "id": "warm-up", "nodes": [{"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"}],
    "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
              {"source": "C-1", "behavior": "cf", "target": "C-1"}]})


@dataclass
class ServiceState:
    settings: Settings
    metrics: ServiceMetrics
    factory: TranslatorFactory = load_translator
    catalog: MapCatalog | None = None
    planner: Planner | None = None
    load_error: str | None = None
    loaded: asyncio.Event = field(default_factory=asyncio.Event)
    _task: asyncio.Task[None] | None = None

    def open_maps(self) -> None:
        s = self.settings
        bundled = load_bundled(s.maps_dir)
        self.catalog = MapCatalog(SQLiteMapStore(s.db_path), bundled, cache_size=s.map_cache_size)
        self.metrics.track_maps(self.catalog.count)
        log.info("maps open", extra={"event": "maps_open", "bundled": len(bundled),
                                     "uploaded": self.catalog.store.count(),
                                     "db_path": str(s.db_path)})
        if s.api_token is None:
            log.warning("NAVPLAN_API_TOKEN is not set: POST/PUT/DELETE /maps are open to anyone",
                        extra={"event": "writes_open"})

    def _load_model(self) -> Planner:
        s = self.settings
        import torch  # only here: the rest of the service does not need it

        torch.set_num_threads(s.torch_threads)
        directory = resolve_model_dir(s.model_dir, s.model_store)
        t0 = time.perf_counter()
        translator = self.factory(directory)
        info = ModelInfo.describe(translator, directory)
        info.load_seconds = time.perf_counter() - t0
        bundled = self.catalog.bundled if self.catalog is not None else {}
        first = min(bundled) if bundled else None
        warm_map = bundled[first].map if first else _WARMUP_MAP
        info.warmup_seconds = warm_up(translator, warm_map)
        single = load_single(translator, directory) if s.single_engine == "numpy" else None
        if single is not None:
            info.single_engine = "numpy"
            info.warmup_seconds += warm_up(single, warm_map)
        return Planner(translator, info, mode=s.inference, workers=s.worker_threads,
                       max_batch=s.max_batch_size, single=single)

    async def _load(self) -> None:
        try:
            planner = await asyncio.to_thread(self._load_model)
        except Exception as err:  # a broken model must not take /healthz and /maps down
            self.load_error = f"{type(err).__name__}: {err}"
            log.error("model failed to load: %s", self.load_error,
                      extra={"event": "model_failed"})
        else:
            self.planner = planner
            info = planner.info
            self.metrics.set_model(info.name, info.version)
            log.info("model ready", extra={"event": "model_ready", "model": info.label,
                                           "directory": info.directory,
                                           "inference": planner.mode,
                                           "single_engine": info.single_engine,
                                           "load_s": round(info.load_seconds, 3),
                                           "warmup_s": round(info.warmup_seconds, 3)})
        finally:
            self.loaded.set()

    async def start(self) -> None:
        self.open_maps()
        self._task = asyncio.create_task(self._load())

    async def stop(self) -> None:
        if self._task is not None and not self._task.done():
            await asyncio.wait([self._task], timeout=self.settings.shutdown_timeout_s)
        if self.planner is not None:
            await asyncio.to_thread(self.planner.close)
        if self.catalog is not None:
            self.catalog.close()
        log.info("stopped", extra={"event": "stopped"})

    def require_planner(self) -> Planner:
        if self.planner is not None:
            return self.planner
        if self.load_error is not None:
            raise ModelNotReady(f"the translator failed to load: {self.load_error}")
        raise ModelNotReady("the translator is still loading; retry shortly")

    def require_catalog(self) -> MapCatalog:
        if self.catalog is None:
            raise ModelNotReady("the map store is not open yet")
        return self.catalog
