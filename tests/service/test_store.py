"""The SQLite map store and the catalog above it."""

from __future__ import annotations

import sqlite3
import threading
from pathlib import Path

import pytest

from app.maps.schema import NavMap
from app.maps.validate import MapInvalid
from app.service.catalog import MapCatalog, canonical
from app.service.store import MapExists, MapNotFound, MapReadOnly, SQLiteMapStore
from service.helpers import floor


def test_sqlite_file_is_in_wal_mode_and_persists(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "maps.sqlite3"
    store = SQLiteMapStore(path)
    assert store.journal_mode == "wal"
    store.insert("a", '{"id": "a"}', "e1")
    store.close()
    assert path.is_file()
    again = SQLiteMapStore(path)
    row = again.get("a")
    assert row is not None and (row.doc, row.etag) == ('{"id": "a"}', "e1")
    mode = sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0]
    assert mode == "wal"


def test_insert_twice_raises_and_keeps_the_first(tmp_path: Path) -> None:
    store = SQLiteMapStore(tmp_path / "m.sqlite3")
    store.insert("a", "first", "e1")
    with pytest.raises(MapExists, match="'a' already exists"):
        store.insert("a", "second", "e2")
    row = store.get("a")
    assert row is not None and row.doc == "first" and store.count() == 1


def test_upsert_reports_whether_it_created(tmp_path: Path) -> None:
    store = SQLiteMapStore(tmp_path / "m.sqlite3")
    assert store.upsert("a", "one", "e1") is True
    assert store.upsert("a", "two", "e2") is False
    assert store.etag("a") == "e2" and store.etag("b") is None


def test_swap_writes_only_over_the_expected_version(tmp_path: Path) -> None:
    store = SQLiteMapStore(tmp_path / "m.sqlite3")
    store.insert("a", "one", "e1")
    assert store.swap("a", "two", "e2", expected="e0") is False  # someone else's version
    row = store.get("a")
    assert row is not None and (row.doc, row.etag) == ("one", "e1")
    assert store.swap("a", "two", "e2", expected="e1") is True
    assert store.etag("a") == "e2"
    assert store.swap("missing", "x", "e9", expected="e1") is False and store.count() == 1


def test_delete_missing_raises(tmp_path: Path) -> None:
    store = SQLiteMapStore(tmp_path / "m.sqlite3")
    with pytest.raises(MapNotFound, match="no map with id 'x'"):
        store.delete("x")


def test_ids_are_parameters_never_sql(tmp_path: Path) -> None:
    store = SQLiteMapStore(tmp_path / "m.sqlite3")
    evil = "x'); DROP TABLE maps; --"
    store.insert(evil, "doc", "e")
    assert [r.id for r in store.list()] == [evil]
    assert store.count() == 1


def test_threads_writing_at_once_lose_nothing(tmp_path: Path) -> None:
    store = SQLiteMapStore(tmp_path / "m.sqlite3")
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(20):
                store.upsert(f"m{k}-{i}", f"doc {k} {i}", f"e{i}")
        except BaseException as err:  # pragma: no cover - reported below
            errors.append(err)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert not errors and store.count() == 160
    assert all(r.doc == "doc {} {}".format(*r.id[1:].split("-")) for r in store.list())


def test_two_stores_on_one_file_see_each_other(tmp_path: Path) -> None:
    a = SQLiteMapStore(tmp_path / "m.sqlite3")
    b = SQLiteMapStore(tmp_path / "m.sqlite3")
    a.insert("x", "doc", "e1")
    assert b.etag("x") == "e1"


def _catalog(tmp_path: Path) -> MapCatalog:
    bundled = {"test-floor": NavMap.model_validate(floor())}
    return MapCatalog(SQLiteMapStore(tmp_path / "m.sqlite3"), bundled, cache_size=2)


def test_catalog_validates_before_writing(tmp_path: Path) -> None:
    cat = _catalog(tmp_path)
    bad = floor("bad")
    bad["edges"][0]["target"] = "nowhere"
    with pytest.raises(MapInvalid) as err:
        cat.create(bad)
    assert [str(p) for p in err.value.problems] == ["edges[0].target: unknown node 'nowhere'"]
    assert cat.store.count() == 0


def test_catalog_keeps_bundled_maps_read_only(tmp_path: Path) -> None:
    cat = _catalog(tmp_path)
    with pytest.raises(MapExists, match="bundled"):
        cat.create(floor())
    with pytest.raises(MapReadOnly):
        cat.replace("test-floor", floor())
    with pytest.raises(MapReadOnly):
        cat.delete("test-floor")


def test_catalog_sees_a_change_made_by_another_replica(tmp_path: Path) -> None:
    one, two = _catalog(tmp_path), _catalog(tmp_path)
    one.create(floor("shared"))
    first = two.get("shared")
    changed = floor("shared")
    changed["nodes"][0]["name"] = "renamed"
    one.replace("shared", changed)
    second = two.get("shared")
    assert second.etag != first.etag and second.map.nodes[0].name == "renamed"
    assert two.get("shared") is second  # cached while unchanged
    one.delete("shared")
    with pytest.raises(MapNotFound):
        two.get("shared")


def test_etag_is_a_content_hash(tmp_path: Path) -> None:
    m = NavMap.model_validate(floor())
    assert canonical(m) == canonical(NavMap.model_validate(floor()))
    other = floor()
    other["nodes"][0]["x"] = 9.0
    assert canonical(m)[1] != canonical(NavMap.model_validate(other))[1]
