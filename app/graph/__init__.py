"""Graph operations shared by training, decoding and the service."""

from app.graph.behavioral import BehavioralGraph, PlanError, Step
from app.graph.mask import OUTPUT_VOCAB, STOP, GraphTensors, behavior_mask, edge_mask
from app.graph.triplets import Triplet, encode_triplets

__all__ = [
    "OUTPUT_VOCAB",
    "STOP",
    "BehavioralGraph",
    "GraphTensors",
    "PlanError",
    "Step",
    "Triplet",
    "behavior_mask",
    "edge_mask",
    "encode_triplets",
]
