"""What one running service holds, and how it starts and stops.

Start-up opens the map store, then loads and warms up the translator (off the
event loop), before the server takes its first request. Either failing ends
start-up with :class:`StartupFailed`: one line that names the file and the
setting to fix, logged here once; under uvicorn the process then exits 3.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass
from pathlib import Path

from app.errors import ServiceError
from app.maps.schema import NavMap
from app.maps.validate import MapInvalid
from app.service.catalog import MapCatalog, load_bundled
from app.service.inference import (
    ModelInfo,
    ModelNotReady,
    Planner,
    TranslatorFactory,
    load_translator,
    resolve_fine_model_dir,
    resolve_model_dir,
    warm_up,
)
from app.service.logging import get_logger
from app.service.metrics import ServiceMetrics
from app.service.settings import Settings
from app.service.store import open_store

__all__ = ["ServiceState", "StartupFailed"]

log = get_logger("service")

# Used for the warm-up pass when no map is bundled.
_WARMUP_MAP = NavMap.model_validate({
    "id": "warm-up", "nodes": [{"id": "O-1", "type": "office"}, {"id": "C-1", "type": "corridor"}],
    "edges": [{"source": "O-1", "behavior": "oor", "target": "C-1"},
              {"source": "C-1", "behavior": "cf", "target": "C-1"}]})


class StartupFailed(ServiceError):
    """The service cannot start; the message is one line naming what to fix."""


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text if text else type(err).__name__


@dataclass
class ServiceState:
    settings: Settings
    metrics: ServiceMetrics
    factory: TranslatorFactory = load_translator
    catalog: MapCatalog | None = None
    planner: Planner | None = None
    startup_error: str | None = None

    def open_maps(self) -> None:
        s = self.settings
        bundled = load_bundled(s.maps_dir)
        self.catalog = MapCatalog(open_store(s), bundled, cache_size=s.map_cache_size)
        self.metrics.track_maps(self.catalog.count)
        log.info("maps open", extra={"event": "maps_open", "bundled": len(bundled),
                                     "uploaded": self.catalog.store.count(),
                                     "store": self.catalog.store.where})
        if s.api_token is None:
            log.warning("NAVPLAN_API_TOKEN is not set: POST/PUT/DELETE /maps are open to anyone",
                        extra={"event": "writes_open"})

    def _load_model(self, directory: Path, fine: Path | None) -> Planner:
        s = self.settings
        import torch  # only here: the rest of the service does not need it

        torch.set_num_threads(s.torch_threads)
        t0 = time.perf_counter()
        translator = self.factory(directory) if fine is None else \
            self.factory(directory, fine_dir=fine)
        info = ModelInfo.describe(translator, directory, fine)
        info.load_seconds = time.perf_counter() - t0
        bundled = self.catalog.bundled if self.catalog is not None else {}
        first = min(bundled) if bundled else None
        warm_map = bundled[first].map if first else _WARMUP_MAP
        info.warmup_seconds = warm_up(translator, warm_map)
        return Planner(translator, info, mode=s.inference, workers=s.worker_threads,
                       max_batch=s.max_batch_size)

    async def _load(self) -> None:
        s = self.settings
        directory: Path | None = None
        try:
            directory = resolve_model_dir(s.model_dir, s.model_store)
            fine = resolve_fine_model_dir(s.fine_model_dir, s.model_store)
            self.planner = await asyncio.to_thread(self._load_model, directory, fine)
        except Exception as err:
            setting = (f"NAVPLAN_MODEL_DIR={s.model_dir}" if s.model_dir is not None else
                       f"NAVPLAN_MODEL_DIR is unset, so {s.model_store / 'default'} names it")
            if "fine-grained maps" in str(err):
                setting = (f"NAVPLAN_FINE_MODEL_DIR={s.fine_model_dir}"
                           if s.fine_model_dir is not None else
                           f"NAVPLAN_FINE_MODEL_DIR is unset, so "
                           f"{s.model_store / 'default-fine'} names it")
            reason = _one_line(err)
            if directory is not None and str(directory) not in reason:
                reason = f"{directory}: {reason}"
            raise StartupFailed(f"cannot load the model ({setting}): {reason}") from err
        info = self.planner.info
        self.metrics.set_models({"place-level": info.label, "fine-grained": info.fine_model}
                                if info.fine_model else {"all": info.label})
        log.info("model ready", extra={"event": "model_ready", "model": info.label,
                                       "directory": info.directory,
                                       "inference": self.planner.mode,
                                       "engine": info.engine,
                                       "load_s": round(info.load_seconds, 3),
                                       "warmup_s": round(info.warmup_seconds, 3)})

    def _open(self) -> None:
        s = self.settings
        try:
            self.open_maps()
        except MapInvalid as err:  # a bundled map
            raise StartupFailed(f"cannot open the maps (NAVPLAN_MAPS_DIR={s.maps_dir}): "
                                f"{_one_line(err)}") from err
        except Exception as err:
            reason = _one_line(err)
            if "NAVPLAN_" not in reason:  # the stores' own errors name their setting
                where = ("NAVPLAN_DATABASE_URL" if s.database_url is not None
                         else f"NAVPLAN_DB_PATH={s.db_path}")
                reason = f"{where}: {reason}"
            raise StartupFailed(f"cannot open the map store: {reason}") from err

    async def start(self) -> None:
        """Open the maps, then load the model; :class:`StartupFailed` if either fails."""
        try:
            self._open()
            await self._load()
        except StartupFailed as err:
            self.startup_error = str(err)
            log.error("%s", err, extra={"event": "startup_failed"})
            await self.stop()
            raise

    async def stop(self) -> None:
        if self.planner is not None:
            await asyncio.to_thread(self.planner.close)
        if self.catalog is not None:
            self.catalog.close()
        log.info("stopped", extra={"event": "stopped"})

    def require_planner(self) -> Planner:
        if self.planner is not None:
            return self.planner
        raise ModelNotReady("the translator is not loaded: the service has not started")

    def require_catalog(self) -> MapCatalog:
        if self.catalog is None:
            raise ModelNotReady("the map store is not open yet")
        return self.catalog
