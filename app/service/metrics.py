"""Prometheus metrics of the service, on a registry of its own (one per app).

Labels carry only route templates (``/maps/{map_id}``), methods from a fixed
set, status codes, the names of the word rules that hold plans and the model's name and
version: never a map id or an instruction. No ``*_created`` series: they double the
output and say nothing a scraper needs.

Under ``navplan serve --workers N`` each worker process counts on its own, into files of
a directory the supervisor names in ``PROMETHEUS_MULTIPROC_DIR`` (prometheus_client's
multiprocess mode), and a scrape of ``/metrics`` on any worker reads them all: counters
and histograms summed over the processes, the gauges as their latest value (the maps)
or their largest (the model).

>>> m = ServiceMetrics()
>>> m.observe_request("/plan", "POST", 200, 0.004)
>>> b'navplan_http_requests_total{method="POST",route="/plan",status="200"} 1.0' in m.render()
True
>>> b"_created" in m.render()
False
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    disable_created_metrics,
    values,
)
from prometheus_client.exposition import generate_latest
from prometheus_client.multiprocess import MultiProcessCollector

__all__ = ["CONTENT_TYPE", "MULTIPROCESS_DIR", "ServiceMetrics"]

MULTIPROCESS_DIR = "PROMETHEUS_MULTIPROC_DIR"  # prometheus_client reads it when imported

CONTENT_TYPE = CONTENT_TYPE_LATEST
LATENCY_BUCKETS = (0.001, 0.0025, 0.005, 0.0075, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0,
                   2.5, 5.0, 10.0)
STEP_BUCKETS = (1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40)

disable_created_metrics()  # process-wide in prometheus_client, and wanted so


class ServiceMetrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        # One of several processes: prometheus_client keeps values in files, as it chose
        # when imported (so an environment set later changes nothing here either).
        self.shared = values.ValueClass is not values.MutexValue
        self._maps: Callable[[], int] | None = None
        r = self.registry
        self.requests = Counter("navplan_http_requests", "HTTP requests answered.",
                                ["route", "method", "status"], registry=r)
        self.duration = Histogram("navplan_http_request_duration_seconds",
                                  "Time to answer an HTTP request.", ["route"],
                                  buckets=LATENCY_BUCKETS, registry=r)
        self.inference = Histogram("navplan_plan_inference_seconds",
                                   "Time the translator took for one plan (queueing included).",
                                   buckets=LATENCY_BUCKETS, registry=r)
        self.decode_steps = Histogram("navplan_plan_decode_steps",
                                      "Decoder steps of one plan.", buckets=STEP_BUCKETS,
                                      registry=r)
        self.held = Counter("navplan_plans_held", "Plans a word rule chose over the model's "
                            "likeliest (named_goals, landmark_goals).", ["rule"], registry=r)
        self.maps_loaded = Gauge("navplan_maps_loaded", "Maps the service can plan on.",
                                 registry=r, multiprocess_mode="mostrecent")
        self.model_info = Gauge("navplan_model_info", "The loaded translators (value 1), by the "
                                "maps each plans: all, or place-level and fine-grained.",
                                ["name", "version", "maps"], registry=r,
                                multiprocess_mode="max")

    def observe_request(self, route: str, method: str, status: int, seconds: float) -> None:
        self.requests.labels(route=route, method=method, status=str(status)).inc()
        self.duration.labels(route=route).observe(seconds)

    def observe_plan(self, seconds: float, decode_steps: int, held: Sequence[str] = ()) -> None:
        self.inference.observe(seconds)
        self.decode_steps.observe(decode_steps)
        for rule in held:
            self.held.labels(rule=rule).inc()

    def track_maps(self, count: Callable[[], int]) -> None:
        """Report ``count()`` as the maps gauge, read at each scrape."""
        self._maps = count

    def set_models(self, loaded: Mapping[str, str]) -> None:
        """Which translator plans which maps: ``{"all": "name@version"}`` for one model, or
        one each for ``place-level`` and ``fine-grained`` maps.

        >>> m = ServiceMetrics()
        >>> m.set_models({"place-level": "edge-pointer@1a2b", "fine-grained": "fine@3c"})
        >>> b'navplan_model_info{maps="fine-grained",name="fine",version="3c"} 1.0' in m.render()
        True
        """
        self.model_info.clear()
        for maps, label in loaded.items():
            name, _, version = label.rpartition("@")
            self.model_info.labels(name=name, version=version, maps=maps).set(1)

    def render(self) -> bytes:
        if self._maps is not None:  # set, not a function gauge: those stay in one process
            self.maps_loaded.set(self._maps())
        if not self.shared:
            return generate_latest(self.registry)
        every = CollectorRegistry()
        MultiProcessCollector(every)
        return generate_latest(every)
