"""Per-object content hashes of a map."""

import gc

from app.maps.fingerprints import map_fingerprint, routes_fingerprint
from app.maps.schema import NavMap, Route

DOC = {"id": "m", "nodes": [{"id": "O-0", "type": "office"}, {"id": "C-0", "type": "corridor"}],
       "edges": [{"source": "O-0", "behavior": "oor", "target": "C-0"},
                 {"source": "C-0", "behavior": "cf", "target": "C-0"}]}


def test_equal_maps_share_a_fingerprint_and_an_edited_copy_does_not():
    m = NavMap.model_validate(DOC)
    assert map_fingerprint(m) == map_fingerprint(NavMap.model_validate(DOC))
    driven = m.model_copy(update={"routes": [Route(plan="O-0 oor C-0 cf C-0")]})
    assert map_fingerprint(driven) != map_fingerprint(m)
    assert routes_fingerprint(m) == 0 and routes_fingerprint(driven) != 0
    fewer = NavMap.model_validate({**DOC, "edges": DOC["edges"][:1]})
    assert map_fingerprint(fewer) != map_fingerprint(m)


def test_a_collected_map_leaves_no_cached_hash_for_a_later_map():
    hashes = set()
    for k in range(50):  # new objects may reuse a dead one's id; each must hash its own routes
        m = NavMap.model_validate({**DOC, "routes": [{"plan": "O-0 oor C-0" + " cf C-0" * k}]})
        hashes.add(routes_fingerprint(m))
        del m
        gc.collect()
    assert len(hashes) == 50
