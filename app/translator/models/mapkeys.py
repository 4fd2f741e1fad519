"""Stable keys of a map's structure and of its nodes, shared by both inference engines.

A map memory entry is found by these keys, so they must not change between
training and serving, nor between processes (``zlib.crc32``, not ``hash``).

>>> memory_slot(7, "C-1") == memory_slot(7, "C-1") and 0 < memory_slot(7, "C-1") < MEMORY_BUCKETS
True
"""

from __future__ import annotations

import zlib

from app.graph.behavioral import BehavioralGraph
from app.maps.notation import format_triplets

__all__ = ["MEMORY_BUCKETS", "map_key", "memory_slot"]

MEMORY_BUCKETS = 8192  # hashed (map, node) slots; 0 is "no memory"


def map_key(graph: BehavioralGraph) -> int:
    """A stable 31-bit key of the map's structure: the same triplets, the same key."""
    return zlib.crc32(format_triplets(graph.map).encode()) & 0x7FFFFFFF


def memory_slot(key: int, node: str) -> int:
    return 1 + zlib.crc32(node.encode(), key) % (MEMORY_BUCKETS - 1)
