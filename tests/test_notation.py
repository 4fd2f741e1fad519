"""The paper's triplet notation: parsing, formatting and the round trip with JSON."""

from __future__ import annotations

import pytest
from map_factory import navmap, place_level_doc

from app.maps.notation import format_triplets, map_from_triplets, parse_triplets
from app.maps.validate import MapInvalid


def edge_set(m: object) -> set[tuple[str, str, str, tuple[tuple[str, str, int | None], ...]]]:
    return {(e.source, e.behavior, e.target,
             tuple((lm.type, lm.side, lm.count) for lm in e.landmarks))
            for e in m.edges}  # type: ignore[attr-defined]


def test_parse_keeps_order_and_attributes() -> None:
    rows = parse_triplets("O-0 oor C-1 ; C-1 cf[2lamp-r,vase-l] C-1 ;")
    assert [(s, b, t) for s, b, t, _ in rows] == [("O-0", "oor", "C-1"), ("C-1", "cf", "C-1")]
    lamp, vase = rows[1][3]
    assert (lamp.type, lamp.side, lamp.count) == ("lamp", "right", 2)
    assert (vase.type, vase.side, vase.count) == ("vase", "left", None)


def test_format_is_alphabetical_with_attribute_tokens() -> None:
    text = format_triplets(navmap(place_level_doc()))
    parts = text.split(" ; ")
    assert parts == sorted(parts) and len(parts) == 15
    assert "C-1 cf[vase-l] C-1" in parts and "C-2 ior[lamp-r] R-1" in parts


def test_json_to_notation_to_map_keeps_edges_and_types() -> None:
    original = navmap(place_level_doc())
    back = map_from_triplets(original.id, format_triplets(original))
    assert edge_set(back) == edge_set(original)
    types = {n.id: n.type for n in original.nodes}
    assert {n.id: n.type for n in back.nodes} == types
    names = {n.id: n.name for n in back.nodes}
    assert names["O-2"] == "office-2" and names["R-1"] == "room-1" and names["K-1"] is None
    assert format_triplets(back) == format_triplets(original)


def test_notation_round_trip_is_exact() -> None:
    text = "B-0 ool C-0 ; C-0 cf[2chair-l,vase-r] C-0 ; C-0 chs C-1 ; C-0 ior B-0 ; L-3 oio R-1"
    assert format_triplets(map_from_triplets("m", text)) == text


@pytest.mark.parametrize(("text", "message"), [
    ("O-0 oor", "triplets[0]: expected 'source behavior target', got 'O-0 oor'"),
    ("O-0 oor C-1 ; C-1 c!f C-1", "triplets[1]: bad behavior token 'c!f'"),
    ("O-0 oor[lamp] C-1", "triplets[0]: bad landmark 'lamp' (expected like '2lamp-r')"),
    ("O-0 oor[plant-l] C-1", "triplets[0]: bad landmark 'plant-l': unknown type 'plant'"),
    ("X-0 oor C-1", "X-0: cannot infer a type from the prefix of 'X-0'"),
    ("O-0 fly C-1", "edges[0].behavior: unknown behavior 'fly'"),
    ("C-1 oor O-0", "edges[0].source: 'oor' needs a source of type"),
])
def test_bad_notation_names_the_problem(text: str, message: str) -> None:
    with pytest.raises(MapInvalid) as err:
        map_from_triplets("m", text)
    assert str(err.value.problems[0]).startswith(message)
