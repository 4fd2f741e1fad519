"""One exception tree for the translator; messages name the offending thing.

>>> str(UnknownStart("X-9", "floor-7"))
"start node 'X-9' is not in map 'floor-7'"
>>> issubclass(UnknownStart, TranslatorInputError) and issubclass(ModelStoreError, TranslatorError)
True
"""

from __future__ import annotations

__all__ = [
    "EmptyInstruction",
    "ModelBuildError",
    "ModelStoreError",
    "TranslatorError",
    "TranslatorInputError",
    "UnknownStart",
]


class TranslatorError(Exception):
    """Base of every error the translator raises on purpose."""


class TranslatorInputError(TranslatorError, ValueError):
    """A planning request cannot be served as given (the caller's fault)."""


class UnknownStart(TranslatorInputError):
    def __init__(self, start: str, map_id: str):
        self.start = start
        self.map_id = map_id
        super().__init__(f"start node {start!r} is not in map {map_id!r}")


class EmptyInstruction(TranslatorInputError):
    def __init__(self, detail: str = "the instruction is empty"):
        super().__init__(detail)


class ModelStoreError(TranslatorError):
    """A model folder is missing a file, or a file is corrupted or does not match."""


class ModelBuildError(TranslatorError):
    """A configuration names a model that cannot be built here (e.g. a missing module)."""
