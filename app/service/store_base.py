"""What every map store is: the :class:`MapStore` interface, its rows, errors and migrations.

The implementations are :class:`app.service.store.SQLiteMapStore` and
:class:`app.service.store_postgres.PostgresMapStore`;
:func:`app.service.store.open_store` picks one from the settings.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime

from app.errors import ServiceError

__all__ = [
    "Change",
    "MapChanged",
    "MapExists",
    "MapNotFound",
    "MapReadOnly",
    "MapStore",
    "MapStoreError",
    "MapStoreUnavailable",
    "StoredMap",
    "pending",
    "utc_now",
]


def utc_now() -> str:
    """Now, as a stored map's ``updated_at`` says it: ISO 8601, UTC, to the millisecond."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


class MapStoreError(ServiceError):
    """Base of the store's errors about one map; each names the map."""

    def __init__(self, map_id: str, message: str):
        self.map_id = map_id
        super().__init__(message)


class MapNotFound(MapStoreError):
    def __init__(self, map_id: str):
        super().__init__(map_id, f"no map with id {map_id!r}")


class MapExists(MapStoreError):
    def __init__(self, map_id: str, *, bundled: bool = False):
        how = " as a bundled, read-only map" if bundled else ""
        super().__init__(map_id, f"map {map_id!r} already exists{how}; "
                         "use PUT /maps/{id} to replace an uploaded map")


class MapReadOnly(MapStoreError):
    def __init__(self, map_id: str):
        super().__init__(map_id, f"map {map_id!r} is bundled with the service and read-only")


class MapChanged(MapStoreError):
    """A write conditioned on a version (``If-Match``) that is no longer the map's."""

    def __init__(self, map_id: str, etag: str, expected: str):  # expected: quoted
        self.etag = etag
        super().__init__(map_id, f"map {map_id!r} is now at version {etag!r}, not the "
                         f"{expected} the request was made for; read it again")


class MapStoreUnavailable(ServiceError):
    """The database cannot be opened or reached; the message names the setting to fix."""


@dataclass(frozen=True)
class StoredMap:
    id: str
    doc: str  # canonical JSON of the map
    etag: str  # changes whenever ``doc`` does
    updated_at: str  # ISO 8601, UTC (utc_now)


# What a locked edit computes from the current row: the new (doc, etag).
Change = Callable[[StoredMap], tuple[str, str]]


class MapStore(ABC):
    """Uploaded map documents by id. Every write is one atomic transaction."""

    where: str  # the database, for logs and messages (never a password)
    schema_version: int

    @abstractmethod
    def get(self, map_id: str) -> StoredMap | None: ...

    @abstractmethod
    def etag(self, map_id: str) -> str | None:
        """The current etag, or None; cheap, so callers can check a cache on every read."""

    @abstractmethod
    def list(self) -> list[StoredMap]: ...

    @abstractmethod
    def count(self) -> int: ...

    @abstractmethod
    def insert(self, map_id: str, doc: str, etag: str) -> None:
        """Add a map; raise :class:`MapExists` if the id is taken."""

    @abstractmethod
    def upsert(self, map_id: str, doc: str, etag: str) -> bool:
        """Add or replace a map; return True when it was new."""

    @abstractmethod
    def update(self, map_id: str, change: Change) -> StoredMap:
        """Replace a map by ``change(current)`` while no writer in any process can write it.

        Raise :class:`MapNotFound` when there is no such map; whatever ``change``
        raises aborts the write and propagates.
        """

    @abstractmethod
    def delete(self, map_id: str) -> None:
        """Remove a map; raise :class:`MapNotFound` if there is none."""

    def close(self) -> None:  # noqa: B027 - optional for stores without resources
        """Release connections."""


def pending(found: int, migrations: Sequence[str], where: str) -> list[tuple[int, str]]:
    """The (version, statement) pairs to run on a schema at version ``found``.

    >>> pending(1, ["a", "b"], "x")
    [(2, 'b')]
    >>> pending(3, ["a"], "NAVPLAN_DB_PATH=x")
    Traceback (most recent call last):
    ...
    app.service.store_base.MapStoreUnavailable: NAVPLAN_DB_PATH=x: the map store's schema is at \
version 3, newer than the 1 this navplan knows; run a newer navplan
    """
    if found > len(migrations):
        raise MapStoreUnavailable(f"{where}: the map store's schema is at version {found}, "
                                  f"newer than the {len(migrations)} this navplan knows; "
                                  "run a newer navplan")
    return [(v, sql) for v, sql in enumerate(migrations, 1) if v > found]
