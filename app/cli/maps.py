"""``navplan maps validate|show|render|refine``.

Errors in the input (a missing file, bad JSON, an invalid map, an unknown
start, an impossible plan) are one line each on stderr and exit status 1.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from app.graph.behavioral import BehavioralGraph, PlanError
from app.graph.trace import count_paths, parse_behaviors, trace_behaviors
from app.graph.triplets import encode_triplets
from app.maps.notation import format_edge
from app.maps.schema import NavMap
from app.maps.validate import (
    MapInvalid,
    Problem,
    ValidationReport,
    parse_document,
    summarize,
    validate_map,
)
from app.refine import refine_map
from app.refine.orient import refine_layout

app = typer.Typer(help="Validate, inspect and draw map files.", no_args_is_help=True)

MAX_SHOWN_PATHS = 10


def _fail(message: str) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(1)


def _read(path: Path) -> tuple[Any, Problem | None]:
    """The parsed JSON document, or the one problem that stops it being read."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, Problem("(file)", "no such file")
    except (OSError, UnicodeDecodeError) as err:
        return None, Problem("(file)", f"cannot read: {err}")
    try:
        return parse_document(text), None
    except ValueError as err:
        return None, Problem("(file)", f"not JSON: {err}")


def _report(path: Path) -> ValidationReport:
    doc, problem = _read(path)
    if problem is not None:
        return ValidationReport([problem])
    return validate_map(doc)


def _load(path: Path) -> tuple[NavMap, ValidationReport]:
    """A valid map from ``path``, or exit 1 naming the first problem (and how many)."""
    report = _report(path)
    if not report.ok or report.map is None:
        first = report.errors[0] if report.errors else Problem("(map)", "invalid")
        more = f" (and {len(report.errors) - 1} more; run 'navplan maps validate')" \
            if len(report.errors) > 1 else ""
        raise _fail(f"{path}: {first}{more}")
    return report.map, report


def _counts(m: NavMap) -> str:
    counts = summarize(m)
    described, marks = counts["described_routes"], counts["landmarks"]
    routes = f", {len(m.routes)} driven routes" if m.routes else ""
    routes += f" ({described} with their instructions)" if described else ""
    routes += f", {marks} landmarks" if marks else ""
    return f"{len(m.nodes)} nodes, {len(m.edges)} edges{routes}"


@app.command()
def validate(files: Annotated[list[Path], typer.Argument(help="map JSON files")]) -> None:
    """Check map files; list every problem as FILE: location: message."""
    bad = 0
    for path in files:
        report = _report(path)
        for w in report.warnings:
            typer.echo(f"{path}: warning: {w}")
        if report.ok and report.map is not None:
            typer.echo(f"{path}: OK ({report.granularity}, {_counts(report.map)})")
            continue
        bad += 1
        for p in report.errors:
            typer.echo(f"{path}: {p}", err=True)
    if bad:
        typer.echo(f"{bad} of {len(files)} file(s) invalid", err=True)
        raise typer.Exit(1)


def _plan(graph: BehavioralGraph, start: str | None, plan: str | None) -> list[str] | None:
    if plan is not None and start is None:
        raise typer.BadParameter("--plan needs --start", param_hint="--plan")
    if start is not None and start not in graph:
        raise _fail(f"start node {start!r} is not in map {graph.id!r}")
    if plan is None:
        return None
    try:
        return parse_behaviors(plan)
    except PlanError as err:
        raise _fail(f"plan {err}") from None


@app.command()
def show(
    file: Annotated[Path, typer.Argument(help="map JSON file")],
    start: Annotated[str | None, typer.Option(help="start node: its triplets come first")] = None,
    plan: Annotated[str | None, typer.Option(help='behaviors, e.g. "oor cf lt"')] = None,
) -> None:
    """Print a map's triplets and, with --start and --plan, the node paths the plan takes."""
    m, report = _load(file)
    graph = BehavioralGraph(m)
    behaviors = _plan(graph, start, plan)
    typer.echo(f"{m.id}: {report.granularity}, {_counts(m)}")
    if start is None:
        lines = sorted(format_edge(e) for e in m.edges)
    else:
        lines = [str(t) for t in encode_triplets(graph, start, ordered=True,
                                                 max_triplets=len(m.edges)).triplets]
    for line in lines:
        typer.echo(f"  {line}")
    if behaviors is None or start is None:
        return
    try:
        trace_behaviors(graph, start, behaviors)
    except PlanError as err:
        raise _fail(f"plan {err}") from None
    total = count_paths(graph, start, behaviors)
    paths = graph.paths(start, behaviors, limit=MAX_SHOWN_PATHS)
    typer.echo(f"plan {' '.join(behaviors) or '(empty)'}: {total} consistent path(s)")
    for path in paths:
        steps = " ".join(f"{b} {t}" for b, t in zip(behaviors, path[1:], strict=True))
        typer.echo(f"  {start} {steps}".rstrip())
    if total > len(paths):
        typer.echo(f"  ... and {total - len(paths)} more")


@app.command()
def render(
    file: Annotated[Path, typer.Argument(help="map JSON file")],
    output: Annotated[Path, typer.Option("-o", "--output", help="out.svg or out.png")],
    start: Annotated[str | None, typer.Option(help="start node of the route")] = None,
    plan: Annotated[str | None, typer.Option(help='behaviors, e.g. "oor cf lt"')] = None,
) -> None:
    """Draw a map (and a route) to SVG or PNG."""
    from app.drawing.render import RenderError, render_png, render_svg  # layout: NumPy, slow

    kind = output.suffix.lower()
    if kind not in (".svg", ".png"):
        raise typer.BadParameter("the output must end in .svg or .png", param_hint="-o")
    m, _ = _load(file)
    behaviors = _plan(BehavioralGraph(m), start, plan)
    try:
        data = (render_svg(m, start=start, behaviors=behaviors).encode("utf-8")
                if kind == ".svg" else render_png(m, start=start, behaviors=behaviors))
    except RenderError as err:
        raise _fail(f"plan {err}" if isinstance(err, PlanError) else str(err)) from None
    try:
        output.write_bytes(data)
    except OSError as err:
        raise _fail(f"cannot write {output}: {err}") from None
    typer.echo(f"wrote {output} ({len(data) / 1024:.1f} KiB)")


@app.command()
def refine(
    file: Annotated[Path, typer.Argument(help="place-level map JSON file with driven routes")],
    output: Annotated[Path, typer.Option("-o", "--output", help="the fine-grained map to "
                                         "write (JSON)")],
    from_layout: Annotated[bool, typer.Option(
        "--from-layout", help="also read the corridors off the map's x/y layout (every node "
        "needs x and y; driven routes are then optional), and face the layout's way")] = False,
    new_id: Annotated[str | None, typer.Option("--id", help="the fine map's id (default: "
                                               "the input's)")] = None,
) -> None:
    """Solve a place-level map's corridors from its driven routes (or its layout) and write
    the fine-grained map: position nodes, door sides, junctions and an x/y layout."""
    m, _ = _load(file)
    try:
        refined = refine_layout(m) if from_layout else refine_map(m)
    except MapInvalid as err:
        raise _fail(f"{file}: {err}") from None
    doc = refined.map.model_dump(exclude_none=True)
    if new_id is not None:
        report = validate_map({**doc, "id": new_id})
        if not report.ok:
            raise _fail(f"--id {new_id!r}: {report.errors[0]}")
        doc["id"] = new_id
    text = json.dumps(doc, indent=1) + "\n"
    try:
        output.write_text(text, encoding="utf-8")
    except OSError as err:
        raise _fail(f"cannot write {output}: {err}") from None
    typer.echo(f"wrote {output}: {refined.summary()}")
