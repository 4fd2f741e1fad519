"""The catalog over each store: validation first, read-only bundled maps, replicas in step."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from app.maps.schema import NavMap
from app.maps.validate import MapInvalid
from app.service.catalog import MapCatalog, canonical
from app.service.store import MapChanged, MapExists, MapNotFound, MapReadOnly, MapStore
from service.helpers import floor
from service.parallel import in_threads

MakeCatalog = Callable[[], MapCatalog]


@pytest.fixture
def make_catalog(make_store: Callable[[], MapStore]) -> MakeCatalog:
    """Catalogs on one database, each with its own store and cache: as many replicas."""
    def make() -> MapCatalog:
        bundled = {"test-floor": NavMap.model_validate(floor())}
        return MapCatalog(make_store(), bundled, cache_size=2)
    return make


def test_catalog_validates_before_writing(make_catalog: MakeCatalog) -> None:
    cat = make_catalog()
    bad = floor("bad")
    bad["edges"][0]["target"] = "nowhere"
    with pytest.raises(MapInvalid) as err:
        cat.create(bad)
    assert [str(p) for p in err.value.problems] == ["edges[0].target: unknown node 'nowhere'"]
    assert cat.store.count() == 0


@pytest.mark.parametrize("between", ["delete", "replace"])
def test_a_write_answers_what_it_wrote_whatever_came_between(make_catalog: MakeCatalog,
                                                             between: str) -> None:
    """Another replica deletes or replaces the map between this write and its read-back:
    the write did happen, so it answers its own version, not a 404 or the other's."""
    cat, other = make_catalog(), make_catalog()
    upsert = cat.store.upsert

    def and_then(map_id: str, doc: str, etag: str) -> bool:
        created = upsert(map_id, doc, etag)
        if between == "delete":
            other.delete(map_id)
        else:
            changed = floor(map_id)
            changed["nodes"][0]["name"] = "changed"
            other.replace(map_id, changed)
        return created

    cat.store.upsert = and_then  # type: ignore[method-assign]
    rec, created = cat.replace("raced", floor("raced"))
    assert created and rec.map == NavMap.model_validate(floor("raced"))
    assert rec.etag == canonical(rec.map)[1] and rec.updated_at


def test_catalog_keeps_bundled_maps_read_only(make_catalog: MakeCatalog) -> None:
    cat = make_catalog()
    with pytest.raises(MapExists, match="bundled"):
        cat.create(floor())
    with pytest.raises(MapReadOnly):
        cat.replace("test-floor", floor())
    with pytest.raises(MapReadOnly):
        cat.add_routes("test-floor", [{"plan": "O-1 oor C-1"}])
    with pytest.raises(MapReadOnly):
        cat.delete("test-floor")


def test_a_replica_never_serves_what_another_replaced_or_deleted(
        make_catalog: MakeCatalog) -> None:
    one, two = make_catalog(), make_catalog()
    one.create(floor("shared"))
    first = two.get("shared")
    changed = floor("shared")
    changed["nodes"][0]["name"] = "renamed"
    one.replace("shared", changed)
    second = two.get("shared")
    assert second.etag != first.etag and second.map.nodes[0].name == "renamed"
    assert two.get("shared") is second  # cached while unchanged
    one.add_routes("shared", [{"plan": "O-1 oor C-1 ior O-2"}])
    assert len(two.get("shared").map.routes or []) == 1
    assert [r.id for r in two.list()] == ["shared", "test-floor"]
    one.delete("shared")
    with pytest.raises(MapNotFound):
        two.get("shared")
    assert [r.id for r in two.list()] == ["test-floor"]


def test_route_additions_from_two_replicas_at_once_are_all_kept(
        make_catalog: MakeCatalog) -> None:
    replicas = [make_catalog(), make_catalog()]
    replicas[0].create(floor("hot"))
    plans = [f"O-1 oor C-1{' cf C-1' * k} ior O-2" for k in range(8)]

    def work(k: int) -> None:
        replicas[k % 2].add_routes("hot", [{"plan": plans[k]}])
    in_threads(work)
    held = replicas[1].get("hot").map.routes or []
    assert sorted(r.plan for r in held) == sorted(plans)


def test_if_match_edits_only_the_version_named(make_catalog: MakeCatalog) -> None:
    cat = make_catalog()
    etag = cat.create(floor("m")).etag
    cat.add_routes("m", [{"plan": "O-1 oor C-1 ior O-2"}], if_match=etag)
    with pytest.raises(MapChanged, match=f"not the '{etag}'"):
        cat.add_routes("m", [{"plan": "O-1 oor C-1 ior O-2"}], if_match=etag)
    assert len(cat.get("m").map.routes or []) == 1


def test_a_bad_route_changes_nothing_and_is_located_in_the_request(
        make_catalog: MakeCatalog) -> None:
    cat = make_catalog()
    cat.create(floor("m"))
    cat.add_routes("m", [{"plan": "O-1 oor C-1 ior O-2"}])
    before = cat.get("m").etag
    with pytest.raises(MapInvalid) as err:
        cat.add_routes("m", [{"plan": "O-1 oor C-1 ior O-2"}, {"plan": "O-1 oor C-1 iol K-1"}])
    assert [p.location for p in err.value.problems] == ["routes[1].plan"]
    assert cat.get("m").etag == before
    with pytest.raises(MapInvalid, match="no route 5"):
        cat.remove_routes("m", [5])
    assert cat.remove_routes("m").map.routes in (None, [])


def test_etag_is_a_content_hash() -> None:
    m = NavMap.model_validate(floor())
    assert canonical(m) == canonical(NavMap.model_validate(floor()))
    other = floor()
    other["nodes"][0]["x"] = 9.0
    assert canonical(m)[1] != canonical(NavMap.model_validate(other))[1]
