"""The PostgreSQL map store: one database that several replicas (and their workers) share.

``NAVPLAN_DATABASE_URL=postgresql://...`` selects it (:func:`app.service.store.open_store`).
It keeps SQLite's semantics: ``insert`` is a plain ``INSERT`` whose unique
violation is the 409, ``upsert`` one ``INSERT ... ON CONFLICT`` statement, and
``update`` (route edits) reads the row ``FOR UPDATE`` so that writers on any
replica queue on the row instead of overwriting each other. Replicas never
serve a stale map because the catalog checks the row's etag on every read
(see docs/deploy.md for why that and not LISTEN/NOTIFY).

Connections come from a :class:`psycopg_pool.ConnectionPool`, checked on
checkout, so a database restart costs no failed request once it is back.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from typing import Any

import psycopg
from psycopg.conninfo import conninfo_to_dict
from psycopg_pool import ConnectionPool, PoolTimeout

from app.service.store_base import (
    Change,
    MapExists,
    MapNotFound,
    MapStore,
    MapStoreUnavailable,
    StoredMap,
    pending,
)

__all__ = ["POSTGRES_MIGRATIONS", "PostgresMapStore", "safe_url"]

# Version n is POSTGRES_MIGRATIONS[n - 1]; the version lives in navplan_schema.
POSTGRES_MIGRATIONS = (
    """CREATE TABLE maps (
        id         TEXT PRIMARY KEY,
        doc        TEXT NOT NULL,
        etag       TEXT NOT NULL,
        updated_at TIMESTAMPTZ NOT NULL DEFAULT now()
    )""",
)
# Replicas that start together migrate one after the other under this advisory lock.
_MIGRATION_LOCK = 0x6E617670  # "navp"
_COLUMNS = "id, doc, etag, updated_at"
APPLICATION_NAME = "navplan"  # how the service's connections show in pg_stat_activity


def safe_url(url: str) -> str:
    """The URL without its password, for logs and messages.

    >>> safe_url("postgresql://navplan:s3cret@db:5432/maps")
    'postgresql://navplan@db:5432/maps'
    >>> safe_url("postgresql:///maps?host=/run/postgresql")
    'postgresql://localhost/maps'
    """
    try:
        parts = conninfo_to_dict(url)
    except psycopg.Error:
        return "(an unparsable URL)"
    user = f"{parts['user']}@" if parts.get("user") else ""
    host = str(parts.get("host") or "localhost")
    host = "localhost" if host.startswith("/") else host
    port = f":{parts['port']}" if parts.get("port") else ""
    return f"postgresql://{user}{host}{port}/{parts.get('dbname', '')}"


def _reason(err: BaseException) -> str:
    """psycopg's message on one line."""
    return re.sub(r"\s+", " ", str(err)).strip() or type(err).__name__


def _row(row: tuple[str, str, str, datetime]) -> StoredMap:
    return StoredMap(row[0], row[1], row[2],
                     row[3].astimezone(UTC).isoformat(timespec="milliseconds"))


class PostgresMapStore(MapStore):
    """Uploaded maps in a PostgreSQL table, through a pool of autocommit connections."""

    def __init__(self, url: str, *, pool_size: int = 8, timeout_s: float = 5.0):
        self.where = f"NAVPLAN_DATABASE_URL={safe_url(url)}"
        connect: dict[str, Any] = {"autocommit": True, "application_name": APPLICATION_NAME,
                                   "connect_timeout": max(1, round(timeout_s))}
        try:  # one plain connection first: its error says why, where a pool only times out
            with psycopg.connect(url, **connect) as conn:
                self.schema_version = self._migrate(conn)
            self._pool = ConnectionPool(url, kwargs=connect, min_size=1, max_size=pool_size,
                                        timeout=timeout_s, open=False, name="navplan-maps",
                                        check=ConnectionPool.check_connection)
            self._pool.open(wait=True, timeout=timeout_s)
        except (psycopg.Error, PoolTimeout) as err:
            raise MapStoreUnavailable(f"{self.where}: cannot open the PostgreSQL map store: "
                                      f"{_reason(err)}") from None

    def _migrate(self, conn: psycopg.Connection[Any]) -> int:
        with conn.transaction():
            conn.execute("SELECT pg_advisory_xact_lock(%s)", (_MIGRATION_LOCK,))
            conn.execute("CREATE TABLE IF NOT EXISTS navplan_schema (version INTEGER NOT NULL)")
            row = conn.execute("SELECT version FROM navplan_schema").fetchone()
            found = int(row[0]) if row is not None else 0
            steps = pending(found, POSTGRES_MIGRATIONS, self.where)
            for _, sql in steps:
                conn.execute(sql)
            if row is None:
                conn.execute("INSERT INTO navplan_schema (version) VALUES (%s)",
                             (len(POSTGRES_MIGRATIONS),))
            elif steps:
                conn.execute("UPDATE navplan_schema SET version = %s", (steps[-1][0],))
        return max(found, len(POSTGRES_MIGRATIONS))

    @contextmanager
    def _connection(self) -> Iterator[psycopg.Connection[Any]]:
        try:
            with self._pool.connection() as conn:
                yield conn
        except (psycopg.OperationalError, PoolTimeout) as err:
            raise MapStoreUnavailable(f"{self.where}: {_reason(err)}") from None

    def get(self, map_id: str) -> StoredMap | None:
        with self._connection() as conn:
            row = conn.execute(f"SELECT {_COLUMNS} FROM maps WHERE id = %s",
                               (map_id,)).fetchone()
        return _row(row) if row is not None else None

    def etag(self, map_id: str) -> str | None:
        with self._connection() as conn:
            row = conn.execute("SELECT etag FROM maps WHERE id = %s", (map_id,)).fetchone()
        return str(row[0]) if row is not None else None

    def list(self) -> list[StoredMap]:
        with self._connection() as conn:
            rows = conn.execute(f"SELECT {_COLUMNS} FROM maps ORDER BY id").fetchall()
        return [_row(r) for r in rows]

    def count(self) -> int:
        with self._connection() as conn:
            row = conn.execute("SELECT COUNT(*) FROM maps").fetchone()
        return int(row[0]) if row is not None else 0

    def insert(self, map_id: str, doc: str, etag: str) -> None:
        with self._connection() as conn:
            try:
                conn.execute("INSERT INTO maps (id, doc, etag) VALUES (%s, %s, %s)",
                             (map_id, doc, etag))
            except psycopg.errors.UniqueViolation:
                raise MapExists(map_id) from None

    def upsert(self, map_id: str, doc: str, etag: str) -> bool:
        # xmax is 0 only on a row this statement inserted: one statement, so no race
        # between "did it exist" and the write.
        with self._connection() as conn:
            row = conn.execute(
                "INSERT INTO maps (id, doc, etag) VALUES (%s, %s, %s) ON CONFLICT (id) DO UPDATE "
                "SET doc = excluded.doc, etag = excluded.etag, updated_at = now() "
                "RETURNING (xmax = 0)", (map_id, doc, etag)).fetchone()
        return bool(row[0]) if row is not None else False

    def update(self, map_id: str, change: Change) -> StoredMap:
        with self._connection() as conn, conn.transaction():
            row = conn.execute(f"SELECT {_COLUMNS} FROM maps WHERE id = %s FOR UPDATE",
                               (map_id,)).fetchone()
            if row is None:
                raise MapNotFound(map_id)
            doc, etag = change(_row(row))
            new = conn.execute(
                f"UPDATE maps SET doc = %s, etag = %s, updated_at = now() WHERE id = %s "
                f"RETURNING {_COLUMNS}", (doc, etag, map_id)).fetchone()
        if new is None:  # cannot happen while the row is locked; never a silent success
            raise MapNotFound(map_id)
        return _row(new)

    def delete(self, map_id: str) -> None:
        with self._connection() as conn:
            gone = conn.execute("DELETE FROM maps WHERE id = %s", (map_id,)).rowcount
        if not gone:
            raise MapNotFound(map_id)

    def close(self) -> None:
        self._pool.close()
