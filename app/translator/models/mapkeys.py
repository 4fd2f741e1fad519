"""Stable keys of a map's structure and of its nodes, shared by both inference engines.

A map memory entry is found by these keys, so they must not change between
training and serving, nor between processes (``zlib.crc32``, not ``hash``).

>>> memory_slot(7, "C-1") == memory_slot(7, "C-1") and 0 < memory_slot(7, "C-1") < MEMORY_BUCKETS
True
"""

from __future__ import annotations

import weakref
import zlib

from app.graph.behavioral import BehavioralGraph
from app.maps.notation import format_triplets

__all__ = ["MEMORY_BUCKETS", "map_key", "memory_slot"]

MEMORY_BUCKETS = 8192  # hashed (map, node) slots; 0 is "no memory"


_KEYS: weakref.WeakKeyDictionary[BehavioralGraph, int] = weakref.WeakKeyDictionary()


def map_key(graph: BehavioralGraph) -> int:
    """A stable 31-bit key of the map's structure: the same triplets, the same key, with
    or without landmarks marked on them (a training map that a user marks is still the
    map the memories and landmark goals know). Kept per graph object (a graph's map does
    not change)."""
    key = _KEYS.get(graph)
    if key is None:
        structure = format_triplets(graph.map, landmarks=False)
        key = _KEYS[graph] = zlib.crc32(structure.encode()) & 0x7FFFFFFF
    return key


def memory_slot(key: int, node: str) -> int:
    return 1 + zlib.crc32(node.encode(), key) % (MEMORY_BUCKETS - 1)
