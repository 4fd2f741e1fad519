"""Fixtures for every test folder: a real PostgreSQL server for the PostgreSQL map store.

The server is the one .ci/run started (its URL in ``NAVPLAN_TEST_DATABASE_URL``),
else a throwaway cluster that this test session starts from the local
binaries and stops at its end. Without binaries the PostgreSQL tests skip,
except in CI (``CI`` set), where they fail.
"""

from __future__ import annotations

import os
import tempfile
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from urllib.parse import quote

import pytest
from pg_cluster import URL_VARIABLE, binaries, start, stop

from app.service.store import MapStore, SQLiteMapStore


@pytest.fixture(scope="session")
def postgres_url() -> Iterator[str]:
    """The URL of a PostgreSQL server whose ``postgres`` database the tests may use."""
    given = os.environ.get(URL_VARIABLE, "").strip()
    if given:
        yield given
        return
    if binaries() is None:
        why = f"no PostgreSQL binaries and no {URL_VARIABLE}: apt-get install postgresql"
        if os.environ.get("CI"):
            pytest.fail(f"{why} (CI runs every PostgreSQL test)")
        pytest.skip(why)
    folder = Path(tempfile.mkdtemp(prefix="navplan-pg-"))
    try:
        url = start(folder)
    except RuntimeError as err:
        stop(folder)
        pytest.fail(f"the binaries are there but the throwaway cluster did not start: {err}")
    try:
        yield url
    finally:
        stop(folder)


def in_schema(url: str, schema: str) -> str:
    """``url`` with its tables in ``schema`` (the search path set at connection).

    >>> in_schema("postgresql://u@h:5/db", "t_1")
    'postgresql://u@h:5/db?options=-csearch_path%3Dt_1'
    """
    return f"{url}{'&' if '?' in url else '?'}options={quote(f'-csearch_path={schema}')}"


@pytest.fixture
def pg_url(postgres_url: str) -> Iterator[str]:
    """A URL of the test server whose tables land in a fresh schema, dropped afterwards."""
    import psycopg

    schema = f"t_{uuid.uuid4().hex[:16]}"
    with psycopg.connect(postgres_url, autocommit=True) as conn:
        conn.execute(f"CREATE SCHEMA {schema}")
    try:
        yield in_schema(postgres_url, schema)
    finally:
        with psycopg.connect(postgres_url, autocommit=True) as conn:
            conn.execute(f"DROP SCHEMA {schema} CASCADE")


@pytest.fixture(params=["sqlite", "postgres"])
def make_store(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Callable[[], MapStore]]:
    """Opens stores on one database: each call is another process's (or replica's) view."""
    opened: list[MapStore] = []
    url = request.getfixturevalue("pg_url") if request.param == "postgres" else None

    def make() -> MapStore:
        if url is None:
            store: MapStore = SQLiteMapStore(tmp_path / "m.sqlite3")
        else:
            from app.service.store_postgres import PostgresMapStore

            store = PostgresMapStore(url)
        opened.append(store)
        return store
    yield make
    for store in opened:
        store.close()
