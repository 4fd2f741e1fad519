"""The behavioral navigation map format: schema, validation, notation and drawing."""

from app.maps.schema import (
    BEHAVIORS,
    LANDMARK_TYPES,
    NODE_TYPES,
    Edge,
    Landmark,
    NavMap,
    Node,
)
from app.maps.validate import MapInvalid, Problem, ValidationReport, load_map, validate_map

__all__ = [
    "BEHAVIORS",
    "LANDMARK_TYPES",
    "NODE_TYPES",
    "Edge",
    "Landmark",
    "MapInvalid",
    "NavMap",
    "Node",
    "Problem",
    "ValidationReport",
    "load_map",
    "validate_map",
]
