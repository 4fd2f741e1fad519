"""The paper's textual triplet notation: ``O-0 oor C-1 ; C-1 cf[2lamp-r] C-2 ; ...``.

>>> m = map_from_triplets("demo", "O-0 oor C-1 ; C-1 cf[2lamp-r,vase-l] C-1")
>>> [(n.id, n.type, n.name) for n in m.nodes]
[('C-1', 'corridor', None), ('O-0', 'office', 'office-0')]
>>> m.edges[1].landmarks[0].count
2
>>> format_triplets(m)
'C-1 cf[2lamp-r,vase-l] C-1 ; O-0 oor C-1'
"""

from __future__ import annotations

import re

from app.maps.schema import Edge, Landmark, NavMap
from app.maps.validate import MapInvalid, Problem, validate_map

__all__ = ["PREFIX_TYPES", "format_triplets", "map_from_triplets", "parse_triplets"]

# The dataset's place prefixes: O office, R room, C corridor, K kitchen, B bathroom, H hall, L lab.
PREFIX_TYPES = {"O": "office", "R": "room", "C": "corridor", "K": "kitchen", "B": "bathroom",
                "H": "hall", "L": "lab"}
NAMED_TYPES = {"office", "room", "lab"}
_LANDMARK = re.compile(r"^(\d*)([a-z]+)-([lr])$")
_BEHAVIOR = re.compile(r"^([a-z]+)(?:\[([^\]]*)\])?$")


def _parse_landmark(token: str, where: str) -> Landmark:
    match = _LANDMARK.match(token)
    if not match:
        raise MapInvalid([Problem(where, f"bad landmark {token!r} (expected like '2lamp-r')")])
    count, kind, side = match.groups()
    try:
        return Landmark.model_validate({
            "type": kind, "side": "left" if side == "l" else "right",
            "count": int(count) if count else None})
    except ValueError as err:
        raise MapInvalid([Problem(where, f"bad landmark {token!r}: unknown type {kind!r}")]
                         ) from err


def parse_triplets(text: str) -> list[tuple[str, str, str, list[Landmark]]]:
    """Split the notation into (source, behavior, target, landmarks), in order."""
    out = []
    for i, chunk in enumerate(c.strip() for c in text.strip().split(";")):
        if not chunk:
            continue
        where = f"triplets[{i}]"
        parts = chunk.split()
        if len(parts) != 3:
            raise MapInvalid([Problem(where, f"expected 'source behavior target', got {chunk!r}")])
        src, beh, dst = parts
        match = _BEHAVIOR.match(beh)
        if not match:
            raise MapInvalid([Problem(where, f"bad behavior token {beh!r}")])
        attrs = [a for a in (match.group(2) or "").split(",") if a]
        out.append((src, match.group(1), dst, [_parse_landmark(a, where) for a in attrs]))
    return out


def _infer_node(node_id: str) -> dict[str, str]:
    prefix, _, number = node_id.partition("-")
    node_type = PREFIX_TYPES.get(prefix)
    if node_type is None:
        raise MapInvalid([Problem(node_id, f"cannot infer a type from the prefix of {node_id!r} "
                                  f"(known: {', '.join(PREFIX_TYPES)})")])
    doc = {"id": node_id, "type": node_type}
    if node_type in NAMED_TYPES and number:
        doc["name"] = f"{node_type}-{number}"
    return doc


def map_from_triplets(map_id: str, text: str) -> NavMap:
    """Build and validate a map from the notation, inferring node types from id prefixes."""
    rows = parse_triplets(text)
    ids = sorted({r[0] for r in rows} | {r[2] for r in rows})
    doc = {
        "id": map_id,
        "nodes": [_infer_node(i) for i in ids],
        "edges": [{"source": s, "behavior": b, "target": t,
                   "landmarks": [lm.model_dump(exclude_none=True) for lm in lms]}
                  for s, b, t, lms in rows],
    }
    report = validate_map(doc)
    if not report.ok or report.map is None:
        raise MapInvalid(report.errors)
    return report.map


def format_edge(edge: Edge, *, landmarks: bool = True) -> str:
    """``O-3 ool C-2``; with ``landmarks``, the behavior carries the edge's landmark
    attributes (``C-2 cf[vase-l] C-2``)."""
    behavior = edge.attr_token() if landmarks else edge.behavior
    return f"{edge.source} {behavior} {edge.target}"


def format_triplets(navmap: NavMap, *, landmarks: bool = True) -> str:
    """The notation for a map, in alphabetical order as in the dataset's files; without
    ``landmarks``, its structure alone (the behaviors without their attributes)."""
    return " ; ".join(sorted(format_edge(e, landmarks=landmarks) for e in navmap.edges))


