"""The translator's branch of :mod:`app.errors`; messages name the offending thing.

>>> str(UnknownStart("X-9", "floor-7"))
"start node 'X-9' is not in map 'floor-7'"
>>> issubclass(EmptyInstruction, TranslatorInputError) and issubclass(UnknownStart, InputError)
True
"""

from __future__ import annotations

from app.errors import InputError, ModelStoreError, NavplanError, UnknownStart

__all__ = [
    "EmptyInstruction",
    "ModelBuildError",
    "ModelStoreError",
    "TranslatorError",
    "TranslatorInputError",
    "UnknownStart",
]


class TranslatorError(NavplanError):
    """Base of the errors the translator raises on purpose."""


class TranslatorInputError(TranslatorError, InputError):
    """A planning request cannot be served as given (the caller's fault)."""


class EmptyInstruction(TranslatorInputError):
    def __init__(self, detail: str = "the instruction is empty"):
        super().__init__(detail)


class ModelBuildError(TranslatorError):
    """A configuration names a model that cannot be built here (e.g. a missing module)."""
