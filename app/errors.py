"""navplan's one exception tree: every error raised on purpose is a :class:`NavplanError`.

- :class:`InputError`: a request, a file or a setting cannot be used as given;
- :class:`MapError`: a map is invalid, or a plan cannot run on it;
- :class:`ModelStoreError`: a model folder is missing, corrupt or does not fit;
- :class:`ServiceError`: the service cannot do it now (store, readiness, start-up).

Messages name the offending thing. The service's error table
(:mod:`app.service.errors`) maps these classes to status codes.

>>> str(UnknownStart("X-9", "floor-7"))
"start node 'X-9' is not in map 'floor-7'"
>>> issubclass(UnknownStart, InputError) and issubclass(InputError, NavplanError)
True
"""

from __future__ import annotations

__all__ = ["InputError", "MapError", "ModelStoreError", "NavplanError", "ServiceError",
           "UnknownStart"]


class NavplanError(Exception):
    """Base of every error navplan raises on purpose."""


class InputError(NavplanError, ValueError):
    """A request, file or setting cannot be used as given (the caller's to fix)."""


class MapError(NavplanError, ValueError):
    """A map is invalid, or a plan cannot run on it."""


class ModelStoreError(NavplanError):
    """A model folder is missing a file, or a file is corrupted or does not match."""


class ServiceError(NavplanError):
    """The service cannot serve the request now (its store, its model, its start-up)."""


class UnknownStart(InputError):
    """The start node is not in the map. ``location`` says where the request named it."""

    def __init__(self, start: str, map_id: str, *, location: str = "body.start"):
        self.start = start
        self.map_id = map_id
        self.location = location
        super().__init__(f"start node {start!r} is not in map {map_id!r}")
