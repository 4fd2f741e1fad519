"""Where uploaded maps live: the SQLite store, and :func:`open_store`, which picks the store.

A store keeps map documents as canonical JSON text with an ``etag`` (a hash
of that text); the interface and its errors are :mod:`app.service.store_base`,
re-exported here. It knows nothing of validation or bundled maps: that is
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
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from app.service.store_base import (
    Change,
    MapChanged,
    MapExists,
    MapNotFound,
    MapReadOnly,
    MapStore,
    MapStoreError,
    MapStoreUnavailable,
    StoredMap,
    pending,
    utc_now,
)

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
                           (map_id, doc, etag, utc_now()))
            except sqlite3.IntegrityError:
                raise MapExists(map_id) from None

    def upsert(self, map_id: str, doc: str, etag: str) -> bool:
        with self._transaction() as db:
            exists = db.execute("SELECT 1 FROM maps WHERE id = ?", (map_id,)).fetchone()
            db.execute(
                "INSERT INTO maps (id, doc, etag, updated_at) VALUES (?,?,?,?) "
                "ON CONFLICT(id) DO UPDATE SET doc = excluded.doc, etag = excluded.etag, "
                "updated_at = excluded.updated_at", (map_id, doc, etag, utc_now()))
        return exists is None

    def update(self, map_id: str, change: Change) -> StoredMap:
        with self._transaction() as db:
            row = db.execute(f"SELECT {_COLUMNS} FROM maps WHERE id = ?", (map_id,)).fetchone()
            if row is None:
                raise MapNotFound(map_id)
            doc, etag = change(StoredMap(*row))
            new = StoredMap(map_id, doc, etag, utc_now())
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
