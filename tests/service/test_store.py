"""The map stores, each test run on SQLite and on a real PostgreSQL server."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

import pytest

from app.service.settings import Settings
from app.service.store import (
    MapExists,
    MapNotFound,
    MapStore,
    MapStoreUnavailable,
    SQLiteMapStore,
    StoredMap,
    open_store,
)
from app.service.store_postgres import APPLICATION_NAME, PostgresMapStore
from service.parallel import in_threads

MakeStore = Callable[[], MapStore]


def test_insert_twice_raises_and_keeps_the_first(make_store: MakeStore) -> None:
    store = make_store()
    store.insert("a", "first", "e1")
    with pytest.raises(MapExists, match="'a' already exists"):
        store.insert("a", "second", "e2")
    row = store.get("a")
    assert row is not None and (row.doc, row.etag) == ("first", "e1") and store.count() == 1


def test_upsert_reports_whether_it_created(make_store: MakeStore) -> None:
    store = make_store()
    assert store.upsert("a", "one", "e1") is True
    assert store.upsert("a", "two", "e2") is False
    assert store.etag("a") == "e2" and store.etag("b") is None
    row = store.get("a")
    assert row is not None and row.doc == "two"


def test_rows_carry_a_utc_timestamp_and_list_in_id_order(make_store: MakeStore) -> None:
    store = make_store()
    for map_id in ("b", "a", "c"):
        store.insert(map_id, f"doc {map_id}", "e")
    rows = store.list()
    assert [r.id for r in rows] == ["a", "b", "c"]
    stamp = datetime.fromisoformat(rows[0].updated_at)
    assert stamp.utcoffset() is not None and stamp.utcoffset().total_seconds() == 0


def test_update_writes_what_the_change_returns(make_store: MakeStore) -> None:
    store = make_store()
    store.insert("a", "one", "e1")
    seen: list[StoredMap] = []

    def change(row: StoredMap) -> tuple[str, str]:
        seen.append(row)
        return row.doc + " two", "e2"
    new = store.update("a", change)
    assert [(r.doc, r.etag) for r in seen] == [("one", "e1")]
    assert (new.id, new.doc, new.etag) == ("a", "one two", "e2")
    assert store.get("a") == new
    with pytest.raises(MapNotFound):
        store.update("missing", change)


def test_a_change_that_raises_writes_nothing(make_store: MakeStore) -> None:
    store = make_store()
    store.insert("a", "one", "e1")

    def refuse(row: StoredMap) -> tuple[str, str]:
        raise ValueError("no")
    with pytest.raises(ValueError, match="no"):
        store.update("a", refuse)
    row = store.get("a")
    assert row is not None and (row.doc, row.etag) == ("one", "e1")
    store.insert("b", "doc", "e")  # the store is still usable: nothing left locked


def test_concurrent_updates_from_separate_connections_lose_nothing(
        make_store: MakeStore) -> None:
    make_store().insert("hot", "", "e0")
    stores = [make_store() for _ in range(8)]  # as many processes or replicas

    def work(k: int) -> None:
        for i in range(10):
            stores[k].update("hot", lambda row, i=i: (f"{row.doc}{k}.{i},", f"e-{k}-{i}"))
    in_threads(work)
    row = stores[0].get("hot")
    assert row is not None
    assert sorted(row.doc.rstrip(",").split(",")) == sorted(
        f"{k}.{i}" for k in range(8) for i in range(10))


def test_racing_inserts_and_upserts_have_one_winner(make_store: MakeStore) -> None:
    stores = [make_store() for _ in range(8)]
    won: list[int] = []
    created: list[bool] = []

    def work(k: int) -> None:
        try:
            stores[k].insert("dup", f"doc {k}", f"e{k}")
            won.append(k)
        except MapExists:
            pass
        created.append(stores[k].upsert("fresh", f"doc {k}", f"e{k}"))
    in_threads(work)
    assert len(won) == 1 and stores[0].etag("dup") == f"e{won[0]}"
    assert sorted(created) == [False] * 7 + [True]


def test_delete_removes_and_a_missing_map_raises(make_store: MakeStore) -> None:
    store = make_store()
    store.insert("a", "doc", "e")
    store.delete("a")
    assert store.get("a") is None and store.count() == 0
    with pytest.raises(MapNotFound, match="no map with id 'a'"):
        store.delete("a")


def test_ids_are_parameters_never_sql(make_store: MakeStore) -> None:
    store = make_store()
    evil = "x'); DROP TABLE maps; --"
    store.insert(evil, "doc", "e")
    assert [r.id for r in store.list()] == [evil] and store.count() == 1


def test_threads_sharing_one_store_lose_nothing(make_store: MakeStore) -> None:
    store = make_store()

    def work(k: int) -> None:
        for i in range(20):
            store.upsert(f"m{k}-{i}", f"doc {k} {i}", f"e{i}")
    in_threads(work)
    assert store.count() == 160
    assert all(r.doc == "doc {} {}".format(*r.id[1:].split("-")) for r in store.list())


def test_two_stores_on_one_database_see_each_other(make_store: MakeStore) -> None:
    a, b = make_store(), make_store()
    a.insert("x", "doc", "e1")
    assert b.etag("x") == "e1"
    b.upsert("x", "doc 2", "e2")
    assert a.etag("x") == "e2"
    a.delete("x")
    assert b.get("x") is None


def test_the_schema_is_versioned_and_kept_on_reopening(make_store: MakeStore) -> None:
    first = make_store()
    first.insert("kept", "doc", "e")
    first.close()
    again = make_store()
    assert again.schema_version == first.schema_version == 1
    assert again.etag("kept") == "e"


def test_a_schema_newer_than_the_code_refuses_to_open(make_store: MakeStore,
                                                      tmp_path: Path) -> None:
    store = make_store()
    if isinstance(store, PostgresMapStore):
        with store._pool.connection() as conn:
            conn.execute("UPDATE navplan_schema SET version = 7")
        setting = "NAVPLAN_DATABASE_URL"
    else:
        sqlite3.connect(tmp_path / "m.sqlite3").execute("PRAGMA user_version = 7").close()
        setting = "NAVPLAN_DB_PATH"
    with pytest.raises(MapStoreUnavailable, match=f"^{setting}=.*schema is at version 7, "
                       "newer than the 1 this navplan knows"):
        make_store()


def test_sqlite_file_is_in_wal_mode_and_persists(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "maps.sqlite3"
    store = SQLiteMapStore(path)
    assert store.journal_mode == "wal"
    store.insert("a", '{"id": "a"}', "e1")
    store.close()
    assert SQLiteMapStore(path).etag("a") == "e1"
    assert sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_sqlite_file_from_before_versioning_is_migrated(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite3"
    old = sqlite3.connect(path)
    old.execute("CREATE TABLE maps (id TEXT PRIMARY KEY, doc TEXT NOT NULL, etag TEXT NOT NULL, "
                "updated_at TEXT NOT NULL)")
    old.execute("INSERT INTO maps VALUES ('m', 'doc', 'e', '2024-01-01T00:00:00+00:00')")
    old.commit()
    old.close()
    store = SQLiteMapStore(path)
    assert store.schema_version == 1 and store.etag("m") == "e"
    assert sqlite3.connect(path).execute("PRAGMA user_version").fetchone()[0] == 1


def test_a_corrupt_sqlite_file_names_the_setting(tmp_path: Path) -> None:
    path = tmp_path / "broken.sqlite3"
    path.write_bytes(b"this is not a database" * 100)
    with pytest.raises(MapStoreUnavailable, match=f"^NAVPLAN_DB_PATH={path}: cannot open the "
                       "SQLite map store: file is not a database"):
        open_store(Settings(db_path=path))


def test_an_unreachable_postgres_names_the_setting_and_hides_the_password() -> None:
    import socket

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    url = f"postgresql://navplan:s3cret@127.0.0.1:{port}/maps"
    with pytest.raises(MapStoreUnavailable) as err:
        open_store(Settings(database_url=url))
    message = str(err.value)
    assert message.startswith(f"NAVPLAN_DATABASE_URL=postgresql://navplan@127.0.0.1:{port}/maps:"
                              " cannot open the PostgreSQL map store: ")
    assert "refused" in message and "s3cret" not in message


def test_the_database_url_setting_selects_postgres(pg_url: str) -> None:
    store = open_store(Settings(database_url=pg_url))
    try:
        assert isinstance(store, PostgresMapStore)
        assert store.where.startswith("NAVPLAN_DATABASE_URL=postgresql://postgres@127.0.0.1:")
    finally:
        store.close()
    with pytest.raises(ValueError, match="must start with postgresql://, not 'mysql'"):
        Settings(database_url="mysql://u:p@h/db")
    assert Settings(database_url=" ").database_url is None


def test_connections_the_server_dropped_are_replaced_without_an_error(
        pg_url: str, postgres_url: str) -> None:
    import psycopg

    store = PostgresMapStore(pg_url, pool_size=2)
    try:
        store.insert("a", "doc", "e")
        with psycopg.connect(postgres_url, autocommit=True) as admin:
            row = admin.execute(
                "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity "
                "WHERE application_name = %s AND pid <> pg_backend_pid()",
                (APPLICATION_NAME,)).fetchone()
        assert row is not None and row[0] >= 1  # as a database restart would
        assert store.etag("a") == "e"
        store.upsert("a", "doc 2", "e2")
        assert store.etag("a") == "e2"
    finally:
        store.close()
