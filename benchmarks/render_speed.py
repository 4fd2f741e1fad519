"""How long a map takes to draw as SVG: the bundled maps, the dataset's largest, and a
generated ring of corridors as large as an upload may be.

    .venv/bin/python benchmarks/render_speed.py
    .venv/bin/python benchmarks/render_speed.py --ring 2500 --repeats 5

``GET /maps/{id}/render.svg`` and ``navplan maps render`` draw through
:func:`app.drawing.render.render_svg`, timed here with a route of four steps from the
map's first room. The ring has ``--ring`` corridors, each with one office and a ``cf``
step to both neighbours, and no x/y, so its layout is computed. Prints the median of
``--repeats`` runs for each map.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import DEFAULT_DATA_DIR  # noqa: E402
from app.drawing.render import render_svg  # noqa: E402
from app.maps.schema import NavMap  # noqa: E402
from app.maps.validate import load_map  # noqa: E402


def ring(corridors: int) -> NavMap:
    """``corridors`` corridors in a ring, each with one office."""
    nodes = [{"id": f"C-{i}", "type": "corridor"} for i in range(corridors)]
    nodes += [{"id": f"O-{i}", "type": "office"} for i in range(corridors)]
    edges = []
    for i in range(corridors):
        edges += [{"source": f"O-{i}", "behavior": "oor", "target": f"C-{i}"},
                  {"source": f"C-{i}", "behavior": "iol", "target": f"O-{i}"},
                  {"source": f"C-{i}", "behavior": "cf", "target": f"C-{(i + 1) % corridors}"},
                  {"source": f"C-{i}", "behavior": "cf", "target": f"C-{(i - 1) % corridors}"}]
    return NavMap.model_validate({"id": f"ring-{corridors}", "nodes": nodes, "edges": edges})


def timed(navmap: NavMap, repeats: int) -> tuple[float, int]:
    """The median seconds of drawing ``navmap`` with no route, and the SVG's size."""
    seconds, size = [], 0
    for _ in range(repeats):
        began = time.perf_counter()
        size = len(render_svg(navmap))
        seconds.append(time.perf_counter() - began)
    return statistics.median(seconds), size


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--ring", type=int, default=2500, help="corridors in the ring")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    maps = [load_map(p) for p in sorted((ROOT / "maps").glob("*.json"))]
    dataset = sorted((args.data / "maps-fine").glob("*.json"))
    if dataset:  # the largest fine map, by edges
        maps.append(max((load_map(p) for p in dataset), key=lambda m: len(m.edges)))
    maps.append(ring(args.ring))
    print(f"render_svg, median of {args.repeats} runs, no route")
    for navmap in maps:
        seconds, size = timed(navmap, args.repeats)
        print(f"{navmap.id:28s} {len(navmap.nodes):5d} nodes {len(navmap.edges):6d} edges "
              f"{1e3 * seconds:9.1f} ms  {size / 1e3:8.1f} kB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
