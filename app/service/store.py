"""Where uploaded maps live: a small :class:`MapStore` interface and its SQLite implementation.

The store keeps map documents as canonical JSON text with an ``etag`` (a hash
of that text). It knows nothing of validation or bundled maps: that is
:mod:`app.service.catalog`. A shared server database (PostgreSQL) can take
SQLite's place by implementing the same seven methods.

>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     store = SQLiteMapStore(pathlib.Path(d) / "maps.sqlite3")
...     store.insert("m1", '{"id": "m1"}', "e1")
...     created = store.upsert("m1", '{"id": "m1", "v": 2}', "e2")
...     row = store.get("m1")
...     store.close()
>>> created, row.etag, store.journal_mode
(False, 'e2', 'wal')
"""

from __future__ import annotations

import sqlite3
import threading
from abc import ABC, abstractmethod
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

__all__ = [
    "MapChanged",
    "MapExists",
    "MapNotFound",
    "MapReadOnly",
    "MapStore",
    "MapStoreError",
    "SQLiteMapStore",
    "StoredMap",
]


class MapStoreError(Exception):
    """Base of the store's errors; each names the map."""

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


@dataclass(frozen=True)
class StoredMap:
    id: str
    doc: str  # canonical JSON of the map
    etag: str  # changes whenever ``doc`` does
    updated_at: str  # ISO 8601, UTC


class MapStore(ABC):
    """Uploaded map documents by id. Every write is one atomic transaction."""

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
    def swap(self, map_id: str, doc: str, etag: str, *, expected: str) -> bool:
        """Replace a map only if its etag is still ``expected``; return whether it did."""

    @abstractmethod
    def delete(self, map_id: str) -> None:
        """Remove a map; raise :class:`MapNotFound` if there is none."""

    def close(self) -> None:  # noqa: B027 - optional for stores without resources
        """Release connections."""


_SCHEMA = """
CREATE TABLE IF NOT EXISTS maps (
    id         TEXT PRIMARY KEY,
    doc        TEXT NOT NULL,
    etag       TEXT NOT NULL,
    updated_at TEXT NOT NULL
)
"""


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


class SQLiteMapStore(MapStore):
    """A real SQLite file in WAL mode, shared safely by threads (and by processes).

    One connection serves every thread behind a lock; all SQL is parameterised,
    so no id ever reaches a statement unescaped.
    """

    def __init__(self, path: str | Path, *, timeout_s: float = 5.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, timeout=timeout_s, isolation_level=None,
                                   check_same_thread=False)
        self.journal_mode: str = self._db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.execute(f"PRAGMA busy_timeout={int(timeout_s * 1000)}")
        self._db.execute(_SCHEMA)

    def _row(self, row: tuple[str, str, str, str] | None) -> StoredMap | None:
        return StoredMap(*row) if row is not None else None

    def get(self, map_id: str) -> StoredMap | None:
        with self._lock:
            cur = self._db.execute(
                "SELECT id, doc, etag, updated_at FROM maps WHERE id = ?", (map_id,))
            return self._row(cur.fetchone())

    def etag(self, map_id: str) -> str | None:
        with self._lock:
            row = self._db.execute("SELECT etag FROM maps WHERE id = ?", (map_id,)).fetchone()
        return row[0] if row is not None else None

    def list(self) -> list[StoredMap]:
        with self._lock:
            rows = self._db.execute(
                "SELECT id, doc, etag, updated_at FROM maps ORDER BY id").fetchall()
        return [StoredMap(*r) for r in rows]

    def count(self) -> int:
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM maps").fetchone()[0])

    def insert(self, map_id: str, doc: str, etag: str) -> None:
        with self._lock:
            try:
                self._db.execute("BEGIN IMMEDIATE")
                self._db.execute("INSERT INTO maps (id, doc, etag, updated_at) VALUES (?,?,?,?)",
                                 (map_id, doc, etag, _now()))
                self._db.execute("COMMIT")
            except sqlite3.IntegrityError:
                self._db.execute("ROLLBACK")
                raise MapExists(map_id) from None
            except BaseException:
                self._rollback()
                raise

    def upsert(self, map_id: str, doc: str, etag: str) -> bool:
        with self._lock:
            try:
                self._db.execute("BEGIN IMMEDIATE")
                exists = self._db.execute("SELECT 1 FROM maps WHERE id = ?",
                                          (map_id,)).fetchone() is not None
                self._db.execute(
                    "INSERT INTO maps (id, doc, etag, updated_at) VALUES (?,?,?,?) "
                    "ON CONFLICT(id) DO UPDATE SET doc = excluded.doc, etag = excluded.etag, "
                    "updated_at = excluded.updated_at", (map_id, doc, etag, _now()))
                self._db.execute("COMMIT")
            except BaseException:
                self._rollback()
                raise
        return not exists

    def swap(self, map_id: str, doc: str, etag: str, *, expected: str) -> bool:
        with self._lock:
            try:
                self._db.execute("BEGIN IMMEDIATE")
                done = self._db.execute(
                    "UPDATE maps SET doc = ?, etag = ?, updated_at = ? WHERE id = ? AND etag = ?",
                    (doc, etag, _now(), map_id, expected)).rowcount
                self._db.execute("COMMIT")
            except BaseException:
                self._rollback()
                raise
        return bool(done)

    def delete(self, map_id: str) -> None:
        with self._lock:
            try:
                self._db.execute("BEGIN IMMEDIATE")
                gone = self._db.execute("DELETE FROM maps WHERE id = ?", (map_id,)).rowcount
                self._db.execute("COMMIT")
            except BaseException:
                self._rollback()
                raise
        if not gone:
            raise MapNotFound(map_id)

    def _rollback(self) -> None:
        if self._db.in_transaction:
            self._db.execute("ROLLBACK")

    def close(self) -> None:
        with self._lock:
            self._db.close()
