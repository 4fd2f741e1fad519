"""Small maps built in code for the map, graph and drawing tests."""

from __future__ import annotations

from typing import Any

from app.graph.behavioral import BehavioralGraph
from app.maps.schema import NavMap


def edge(source: str, behavior: str, target: str, *landmarks: tuple[str, str]
         ) -> dict[str, Any]:
    return {"source": source, "behavior": behavior, "target": target,
            "landmarks": [{"type": t, "side": s} for t, s in landmarks]}


def place_level_doc() -> dict[str, Any]:
    """Two corridors; ``C-1 iol`` leads to two offices, so behaviors alone branch.

    O-1 -oor/ool-> C-1 (cf) -lt-> C-2 (cf) -ior-> R-1
                    C-1 -iol-> O-2, O-3 ;  C-2 -rt-> C-1 ; K-1 -oor-> C-2
    """
    return {
        "id": "two-halls",
        "nodes": [
            {"id": "O-1", "type": "office", "name": "office-1"},
            {"id": "O-2", "type": "office", "name": "office-2"},
            {"id": "O-3", "type": "office", "name": "office-3"},
            {"id": "R-1", "type": "room", "name": "room-1"},
            {"id": "K-1", "type": "kitchen"},
            {"id": "C-1", "type": "corridor"},
            {"id": "C-2", "type": "corridor"},
        ],
        "edges": [
            edge("O-1", "oor", "C-1"), edge("O-1", "ool", "C-1"),
            edge("C-1", "cf", "C-1", ("vase", "left")),
            edge("C-1", "iol", "O-2"), edge("C-1", "iol", "O-3"), edge("C-1", "ior", "O-1"),
            edge("O-2", "oor", "C-1"), edge("O-3", "ool", "C-1"),
            edge("C-1", "lt", "C-2"), edge("C-2", "rt", "C-1"),
            edge("C-2", "cf", "C-2"), edge("C-2", "ior", "R-1", ("lamp", "right")),
            edge("R-1", "ool", "C-2"), edge("K-1", "oor", "C-2"), edge("C-2", "iol", "K-1"),
        ],
    }


def fine_grained_doc() -> dict[str, Any]:
    """Corridor C-1 as three decision points; every (node, behavior) has one target."""
    return {
        "id": "fine",
        "nodes": [
            {"id": "O-1", "type": "office", "name": "office-1"},
            {"id": "R-1", "type": "room"},
            {"id": "C-1:0:E", "type": "corridor", "place": "C-1"},
            {"id": "C-1:1:E", "type": "corridor", "place": "C-1"},
            {"id": "C-1:2:E", "type": "corridor", "place": "C-1"},
        ],
        "edges": [
            edge("O-1", "oor", "C-1:0:E"),
            edge("C-1:0:E", "cf", "C-1:1:E", ("vase", "left")),
            edge("C-1:1:E", "cf", "C-1:2:E"),
            edge("C-1:2:E", "iol", "R-1"),
            edge("R-1", "oor", "C-1:2:E"),
        ],
    }


def navmap(doc: dict[str, Any]) -> NavMap:
    return NavMap.model_validate(doc)


def graph(doc: dict[str, Any]) -> BehavioralGraph:
    return BehavioralGraph(navmap(doc))
