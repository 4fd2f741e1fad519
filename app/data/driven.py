"""Driven routes for evaluation: some of a split's plans given to their maps as routes.

A map can carry the routes driven on it (``NavMap.routes``); an edge pointer with
a route memory reads their cf counts. To measure what a few such routes buy on a
map, :func:`split_for_routes` splits every map's examples into two halves with a
seeded shuffle, gives each map up to ``per_map`` plans of its first half as
routes, and returns the second half for scoring. The scored half does not depend
on ``per_map``, so figures for different counts (0 included) compare directly.

>>> from app.data.dataset import Example, Step
>>> from app.maps.schema import NavMap
>>> m = NavMap.model_validate({"id": "m", "nodes": [{"id": "O-1", "type": "office"},
...     {"id": "C-1", "type": "corridor"}], "edges": [
...     {"source": "O-1", "behavior": "oor", "target": "C-1"}]})
>>> ex = [Example("dev", i, "m", "O-1", "exit", (Step("oor", "C-1"),)) for i in range(4)]
>>> scored, maps = split_for_routes(ex, {"m": m}, per_map=1)
>>> len(scored), [r.plan for r in maps["m"].routes]
(2, ['O-1 oor C-1'])
"""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence

from app.data.dataset import Example, format_answer
from app.maps.schema import NavMap, Route

__all__ = ["split_for_routes"]


def split_for_routes(examples: Sequence[Example], maps: Mapping[str, NavMap], *,
                     per_map: int, seed: int = 0, described: bool = False
                     ) -> tuple[list[Example], dict[str, NavMap]]:
    """The examples to score, and the maps with up to ``per_map`` driven routes each;
    ``described`` routes carry their example's instruction too."""
    if per_map < 0:
        raise ValueError(f"routes per map must be 0 or more, got {per_map}")
    by_map: dict[str, list[Example]] = {}
    for ex in examples:
        by_map.setdefault(ex.map_id, []).append(ex)
    rng = random.Random(seed)
    scored: list[Example] = []
    out = dict(maps)
    for map_id in sorted(by_map):
        group = list(by_map[map_id])
        rng.shuffle(group)
        half = len(group) // 2
        scored.extend(group[half:])
        driven = [Route(plan=format_answer(ex.start, ex.plan),
                        instruction=ex.instruction if described else None)
                  for ex in group[:half][:per_map]]
        if driven:
            own = list(maps[map_id].routes or ())
            out[map_id] = maps[map_id].model_copy(update={"routes": own + driven})
    scored.sort(key=lambda ex: (ex.split, ex.line))
    return scored, out
