"""Graph operations shared by training, decoding and the service.

This package imports no torch: the batched tensor form of maps and the output
mask of Eq. 8 live in :mod:`app.translator.decoding.constraints`, imported where they are needed.
"""

from app.graph.behavioral import BehavioralGraph, PlanError, Step
from app.graph.triplets import Triplet, encode_triplets

__all__ = [
    "BehavioralGraph",
    "PlanError",
    "Step",
    "Triplet",
    "encode_triplets",
]
