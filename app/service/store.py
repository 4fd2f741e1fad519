"""Where uploaded maps live: the :class:`MapStore` interface, its errors, and the SQLite store.

The store keeps map documents as canonical JSON text with an ``etag`` (a hash
of that text). It knows nothing of validation or bundled maps: that is
:mod:`app.service.catalog`. :func:`open_store` picks the store the settings
name: SQLite (``NAVPLAN_DB_PATH``, the embedded default) or PostgreSQL
(``NAVPLAN_DATABASE_URL``, :mod:`app.service.store_postgres`), which several
replicas can share. Both keep a schema version and migrate it when they open.

>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     store = SQLiteMapStore(pathlib.Path(d) / "maps.sqlite3")
...     store.insert("m1", '{"id": "m1"}', "e1")
...     created = store.upsert("m1", '{"id": "m1", "v": 2}', "e2")
...     row = store.update("m1", lambda old: (old.doc, "e3"))
...     store.close()
>>> created, row.etag, store.journal_mode, store.schema_version
(False, 'e3', 'wal', 1)
"""

from __future__ import annotations

import sqlite3
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from app.errors import ServiceError

if TYPE_CHECKING:
    from app.service.settings import Settings

__all__ = [
    "MapChanged",
    "MapExists",
    "MapNotFound",
    "MapReadOnly",
    "MapStore",
    "MapStoreError",
    "MapStoreUnavailable",
    "SQLiteMapStore",
    "StoredMap",
    "open_store",
]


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

    def __init__(self, map_id: str, etag: str, expected: str):
        self.etag = etag
        super().__init__(map_id, f"map {map_id!r} is now at version {etag!r}, not the "
                         f"{expected!r} the request was made for; read it again")


class MapStoreUnavailable(ServiceError):
    """The database cannot be opened or reached; the message names the setting to fix."""


@dataclass(frozen=True)
class StoredMap:
    id: str
    doc: str  # canonical JSON of the map
    etag: str  # changes whenever ``doc`` does
    updated_at: str  # ISO 8601, UTC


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
    app.service.store.MapStoreUnavailable: NAVPLAN_DB_PATH=x: the map store's schema is at \
version 3, newer than the 1 this navplan knows; run a newer navplan
    """
    if found > len(migrations):
        raise MapStoreUnavailable(f"{where}: the map store's schema is at version {found}, "
                                  f"newer than the {len(migrations)} this navplan knows; "
                                  "run a newer navplan")
    return [(v, sql) for v, sql in enumerate(migrations, 1) if v > found]


# Version n is MIGRATIONS[n - 1]. Files from before versioning (user_version 0) already
# have the table of version 1, which is why it says IF NOT EXISTS.
SQLITE_MIGRATIONS = (
    """CREATE TABLE IF NOT EXISTS maps (
        id         TEXT PRIMARY KEY,
        doc        TEXT NOT NULL,
        etag       TEXT NOT NULL,
        updated_at TEXT NOT NULL
    )""",
)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


_COLUMNS = "id, doc, etag, updated_at"


class SQLiteMapStore(MapStore):
    """A real SQLite file in WAL mode, shared safely by threads and by processes.

    One connection serves every thread behind a lock; writes take SQLite's write
    lock first (``BEGIN IMMEDIATE``), so writers in other processes queue behind
    them. All SQL is parameterised: no id ever reaches a statement unescaped.
    """

    def __init__(self, path: str | Path, *, timeout_s: float = 5.0):
        self.path = Path(path)
        self.where = f"NAVPLAN_DB_PATH={self.path}"
        self._lock = threading.Lock()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, timeout=timeout_s, isolation_level=None,
                                       check_same_thread=False)
            self.journal_mode: str = self._db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute(f"PRAGMA busy_timeout={int(timeout_s * 1000)}")
            self.schema_version = self._migrate()
        except (sqlite3.Error, OSError) as err:
            raise MapStoreUnavailable(f"{self.where}: cannot open the SQLite map store: "
                                      f"{err}") from None

    def _migrate(self) -> int:
        with self._transaction() as db:
            found = int(db.execute("PRAGMA user_version").fetchone()[0])
            for version, sql in pending(found, SQLITE_MIGRATIONS, self.where):
                db.execute(sql)
                db.execute(f"PRAGMA user_version = {version}")
        return max(found, len(SQLITE_MIGRATIONS))

    @contextmanager
    def _reading(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            try:
                yield self._db
            except sqlite3.OperationalError as err:
                raise MapStoreUnavailable(f"{self.where}: {err}") from None

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction that holds SQLite's write lock from its start."""
        with self._reading() as db:
            db.execute("BEGIN IMMEDIATE")
            try:
                yield db
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise
            db.execute("COMMIT")

    def get(self, map_id: str) -> StoredMap | None:
        with self._reading() as db:
            row = db.execute(f"SELECT {_COLUMNS} FROM maps WHERE id = ?", (map_id,)).fetchone()
        return StoredMap(*row) if row is not None else None

    def etag(self, map_id: str) -> str | None:
        with self._reading() as db:
            row = db.execute("SELECT etag FROM maps WHERE id = ?", (map_id,)).fetchone()
        return row[0] if row is not None else None

    def list(self) -> list[StoredMap]:
        with self._reading() as db:
            rows = db.execute(f"SELECT {_COLUMNS} FROM maps ORDER BY id").fetchall()
        return [StoredMap(*r) for r in rows]

    def count(self) -> int:
        with self._reading() as db:
            return int(db.execute("SELECT COUNT(*) FROM maps").fetchone()[0])

    def insert(self, map_id: str, doc: str, etag: str) -> None:
        with self._transaction() as db:
            try:
                db.execute("INSERT INTO maps (id, doc, etag, updated_at) VALUES (?,?,?,?)",
                           (map_id, doc, etag, _now()))
            except sqlite3.IntegrityError:
                raise MapExists(map_id) from None

    def upsert(self, map_id: str, doc: str, etag: str) -> bool:
        with self._transaction() as db:
            exists = db.execute("SELECT 1 FROM maps WHERE id = ?", (map_id,)).fetchone()
            db.execute(
                "INSERT INTO maps (id, doc, etag, updated_at) VALUES (?,?,?,?) "
                "ON CONFLICT(id) DO UPDATE SET doc = excluded.doc, etag = excluded.etag, "
                "updated_at = excluded.updated_at", (map_id, doc, etag, _now()))
        return exists is None

    def update(self, map_id: str, change: Change) -> StoredMap:
        with self._transaction() as db:
            row = db.execute(f"SELECT {_COLUMNS} FROM maps WHERE id = ?", (map_id,)).fetchone()
            if row is None:
                raise MapNotFound(map_id)
            doc, etag = change(StoredMap(*row))
            new = StoredMap(map_id, doc, etag, _now())
            db.execute("UPDATE maps SET doc = ?, etag = ?, updated_at = ? WHERE id = ?",
                       (new.doc, new.etag, new.updated_at, map_id))
        return new

    def delete(self, map_id: str) -> None:
        with self._transaction() as db:
            gone = db.execute("DELETE FROM maps WHERE id = ?", (map_id,)).rowcount
        if not gone:
            raise MapNotFound(map_id)

    def close(self) -> None:
        with self._lock:
            self._db.close()


def open_store(settings: Settings) -> MapStore:
    """The store the settings name: PostgreSQL when ``NAVPLAN_DATABASE_URL`` is set, else
    the SQLite file ``NAVPLAN_DB_PATH``. Raise :class:`MapStoreUnavailable` naming the
    setting when it cannot be opened."""
    if settings.database_url is not None:
        from app.service.store_postgres import PostgresMapStore

        return PostgresMapStore(settings.database_url.get_secret_value(),
                                pool_size=settings.db_pool_size)
    return SQLiteMapStore(settings.db_path)
