"""Check a map document against the format and report every problem at once.

>>> report = validate_map({"id": "m", "nodes": [{"id": "O-1", "type": "office"}],
...     "edges": [{"source": "O-1", "behavior": "fly", "target": "C-9"}]})
>>> for p in report.errors: print(p)  # doctest: +ELLIPSIS
edges[0].behavior: unknown behavior 'fly' (expected one of ool, oor, iol, ..., chl, chr, chs)
edges[0].target: unknown node 'C-9'
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import ValidationError

from app.errors import MapError
from app.maps.runs import route_disagreements
from app.maps.schema import (
    BEHAVIOR_RULES,
    BEHAVIORS,
    MAX_EDGES,
    MAX_NODES,
    MAX_ROUTES,
    NODE_TYPES,
    NavMap,
)

__all__ = ["MapInvalid", "Problem", "ValidationReport", "load_map", "parse_document",
           "validate_map"]

Granularity = Literal["place-level", "fine-grained"]


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a map, at a JSON location such as ``edges[12].target``."""

    location: str
    message: str
    severity: Literal["error", "warning"] = "error"

    def __str__(self) -> str:
        return f"{self.location}: {self.message}"


@dataclass
class ValidationReport:
    problems: list[Problem] = field(default_factory=list)
    map: NavMap | None = None
    granularity: Granularity | None = None

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "error"]

    @property
    def warnings(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "warning"]

    @property
    def ok(self) -> bool:
        return not self.errors and self.map is not None


class MapInvalid(MapError):
    """A map failed validation; ``problems`` lists every reason."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        shown = "; ".join(str(p) for p in problems[:20])
        more = f" (and {len(problems) - 20} more)" if len(problems) > 20 else ""
        super().__init__(f"invalid map: {shown}{more}")


def _loc(parts: tuple[int | str, ...]) -> str:
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(map)"


def _schema_problems(err: ValidationError) -> list[Problem]:
    problems = []
    for e in err.errors():
        loc = tuple(p for p in e["loc"] if not (isinstance(p, str) and p.startswith("literal[")))
        msg = e["msg"]
        if e["type"] == "literal_error" and loc and loc[-1] == "behavior":
            msg = f"unknown behavior {e['input']!r} (expected one of {', '.join(BEHAVIORS)})"
        elif e["type"] == "literal_error":
            msg = f"unknown value {e['input']!r}: {msg.lower()}"
        elif e["type"] == "string_pattern_mismatch":
            msg = f"invalid id {e['input']!r}: 1-64 letters, digits or _.:@#-"
        elif e["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")
        problems.append(Problem(_loc(loc), msg))
    return problems


def _as_list(value: Any) -> list[Any]:
    return value if isinstance(value, list) else []


def _semantic_problems(doc: dict[str, Any]) -> list[Problem]:
    """Checks across records, done on the raw document so they run beside schema errors."""
    problems: list[Problem] = []
    nodes = _as_list(doc.get("nodes"))
    edges = _as_list(doc.get("edges"))
    if len(nodes) > MAX_NODES:
        problems.append(Problem("nodes", f"{len(nodes)} nodes, more than the {MAX_NODES} allowed"))
    if len(edges) > MAX_EDGES:
        problems.append(Problem("edges", f"{len(edges)} edges, more than the {MAX_EDGES} allowed"))
    types: dict[str, str] = {}
    first_seen: dict[str, int] = {}
    for i, node in enumerate(nodes):
        if not isinstance(node, dict) or not isinstance(node.get("id"), str):
            continue
        nid = node["id"]
        if nid in first_seen:
            problems.append(Problem(f"nodes[{i}].id", f"duplicate node id {nid!r} "
                                    f"(first at nodes[{first_seen[nid]}])"))
            continue
        first_seen[nid] = i
        kind = node.get("type")  # an unknown type is reported once, not again on each edge
        types[nid] = kind if isinstance(kind, str) and kind in NODE_TYPES else ""
    seen_edges: dict[tuple[str, str, str], int] = {}
    for i, edge in enumerate(edges):
        if not isinstance(edge, dict):
            continue
        ends = {k: edge.get(k) for k in ("source", "target")}
        for key, nid in ends.items():
            if isinstance(nid, str) and nid not in types:
                problems.append(Problem(f"edges[{i}].{key}", f"unknown node {nid!r}"))
        src, beh, dst = edge.get("source"), edge.get("behavior"), edge.get("target")
        if not (isinstance(src, str) and isinstance(beh, str) and isinstance(dst, str)):
            continue
        key3 = (src, beh, dst)
        if key3 in seen_edges:
            problems.append(Problem(f"edges[{i}]", f"duplicate edge {src} {beh} {dst} "
                                    f"(first at edges[{seen_edges[key3]}])"))
        seen_edges.setdefault(key3, i)
        rule = BEHAVIOR_RULES.get(beh)
        if rule is None or src not in types or dst not in types:
            continue
        for role, nid, allowed in (("source", src, rule[0]), ("target", dst, rule[1])):
            if types[nid] and types[nid] not in allowed:
                problems.append(Problem(
                    f"edges[{i}].{role}",
                    f"'{beh}' needs a {role} of type {'/'.join(sorted(allowed))}, "
                    f"but {nid!r} is a {types[nid]}"))
    problems.extend(_route_problems(doc.get("routes"), types, set(seen_edges)))
    return problems


def _route_problems(routes: Any, nodes: dict[str, str], edges: set[tuple[str, str, str]]
                    ) -> list[Problem]:
    """Each driven route must run on the map: every step one of its edges."""
    problems: list[Problem] = []
    routes = _as_list(routes)
    if len(routes) > MAX_ROUTES:
        return [Problem("routes", f"{len(routes)} routes, more than the {MAX_ROUTES} allowed")]
    for i, route in enumerate(routes):
        plan = route.get("plan") if isinstance(route, dict) else None
        if not isinstance(plan, str) or not plan:
            continue  # the schema reports it
        where, tokens = f"routes[{i}].plan", plan.split()
        if not tokens:
            problems.append(Problem(where, "the plan is only whitespace"))
            continue
        if len(tokens) % 2 == 0:
            problems.append(Problem(where, "a plan alternates place, behavior, place, ...: "
                                    f"it has {len(tokens)} words, not an odd number"))
            continue
        if tokens[0] not in nodes:
            problems.append(Problem(where, f"the start {tokens[0]!r} is not a node of the map"))
            continue
        for k in range(1, len(tokens), 2):
            step = (tokens[k - 1], tokens[k], tokens[k + 1])
            if step not in edges:
                problems.append(Problem(where, f"step {(k + 1) // 2} ({' '.join(step)}) "
                                        "is not an edge of the map"))
                break
    return problems


def _granularity(m: NavMap) -> tuple[Granularity, list[Problem]]:
    """Fine-grained maps name places and never branch on a (source, behavior) pair."""
    targets: dict[tuple[str, str], list[int]] = defaultdict(list)
    for i, e in enumerate(m.edges):
        targets[(e.source, e.behavior)].append(i)
    branching = {k: v for k, v in targets.items() if len(v) > 1}
    declares_places = m.declares_places
    self_loops = any(e.source == e.target for e in m.edges)
    if declares_places:
        problems = [
            Problem(f"edges[{idx[1]}]", f"fine-grained map (nodes name their place) but "
                    f"{src} {beh} already leads elsewhere (edges[{idx[0]}])")
            for (src, beh), idx in branching.items()
        ]
        return "fine-grained", problems
    if branching or self_loops:
        return "place-level", []
    return "fine-grained", []


def _unplaced_marks(m: NavMap) -> list[Problem]:
    """On a place-level map drawn to scale, a corridor loop's landmarks without x/y: its
    layout twin, which plans it, cannot place them (:mod:`app.refine.layout_marks`)."""
    if not m.drawn_to_scale:
        return []
    out = []
    for i, e in enumerate(m.edges):
        n = sum(lm.xy is None for lm in e.landmarks) if e.behavior == "cf" and \
            e.source == e.target else 0
        if n:
            out.append(Problem(f"edges[{i}].landmarks", f"{n} of the {len(e.landmarks)} "
                               f"landmarks on {e.source}'s corridor loop give no x/y: the map "
                               "is drawn to scale, and without them no door is counted from "
                               "them; give each its x and y, or mark it on the edge into or "
                               "out of the room it stands by", "warning"))
    return out


def _uncounted_corridors(m: NavMap) -> list[Problem]:
    """A place-level map whose corridors hold several doors, drawn without x/y on every
    node and with no driven routes: nothing in it says how many ``cf`` steps lie between
    two doors, so a plan's counts are the model's guess."""
    loops = [e.source for e in m.edges if e.behavior == "cf" and e.source == e.target]
    if not loops or m.drawn_to_scale or m.routes:
        return []
    unplaced = sum(n.x is None or n.y is None for n in m.nodes)
    return [Problem("(map)", f"a place-level map with {len(loops)} corridor loops, no x/y on "
                    f"{unplaced} of its {len(m.nodes)} nodes and no driven routes: nothing in "
                    "it says how many corridor steps lie between two doors, so on a "
                    "building the model was not trained on, plans guess them; give every "
                    "node x and y (the map is then planned on the fine map "
                    "its layout gives), add driven routes, or upload the fine-grained map",
                    "warning")]


def validate_map(doc: Any, *, strict: bool = False) -> ValidationReport:
    """Validate a parsed JSON document; never raises on bad input.

    With ``strict`` no value is coerced (``"y": false`` is an error, not 0.0).
    """
    if not isinstance(doc, dict):
        return ValidationReport([Problem("(map)", "a map must be a JSON object")])
    problems: list[Problem] = []
    parsed: NavMap | None = None
    try:
        parsed = NavMap.model_validate(doc, strict=strict)
    except ValidationError as err:
        problems.extend(_schema_problems(err))
    problems.extend(_semantic_problems(doc))
    report = ValidationReport(problems)
    if parsed is not None and not report.errors:
        report.granularity, extra = _granularity(parsed)
        report.problems.extend(extra)
        report.problems.extend(
            Problem(f"routes[{j}].plan", f"{run} cf steps between {entry} and {exit_}, but "
                    f"routes[{i}] has {first}; that count is left unknown", "warning")
            for i, j, entry, exit_, first, run in route_disagreements(parsed))
        report.problems.extend(_unplaced_marks(parsed))
        if report.granularity == "place-level":
            report.problems.extend(_uncounted_corridors(parsed))
        report.map = parsed if not report.errors else None
    return report


def parse_document(raw: str | bytes) -> Any:
    """The JSON document ``raw`` holds; :class:`ValueError` saying what is wrong where it
    holds none: not UTF-8, not JSON, nested too deeply, or a number too long to read.

    >>> parse_document('{"id": 1}')
    {'id': 1}
    >>> parse_document("[" * 100000 + "]" * 100000)
    Traceback (most recent call last):
    ValueError: nested too deeply to read
    """
    try:
        return json.loads(raw)
    except RecursionError:
        raise ValueError("nested too deeply to read") from None
    except ValueError as err:  # JSONDecodeError, UnicodeDecodeError, a number of 4300 digits
        raise ValueError(str(err).split("; use sys.")[0]) from None


def load_map(source: str | Path | dict[str, Any]) -> NavMap:
    """Read and validate a map from a JSON file or document; raise :class:`MapInvalid`."""
    if isinstance(source, dict):
        doc: Any = source
    else:
        try:
            doc = parse_document(Path(source).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as err:
            raise MapInvalid([Problem(str(source), f"cannot read: {err}")]) from err
        except ValueError as err:
            raise MapInvalid([Problem(str(source), f"not JSON: {err}")]) from err
    report = validate_map(doc)
    if not report.ok or report.map is None:
        raise MapInvalid(report.errors)
    return report.map


def summarize(m: NavMap) -> dict[str, Any]:
    """Counts people look at first: nodes by type, edges by behavior."""
    return {
        "id": m.id,
        "nodes": len(m.nodes),
        "edges": len(m.edges),
        "node_types": dict(Counter(n.type for n in m.nodes)),
        "behaviors": dict(Counter(e.behavior for e in m.edges)),
        "routes": len(m.routes or ()),
        "described_routes": sum(r.instruction is not None for r in m.routes or ()),
        "landmarks": sum(len(e.landmarks) for e in m.edges),
    }
