"""Triplet encoding: alphabetical, ordered around the start, truncation, and the tokens
the model reads."""

from __future__ import annotations

import pytest
from map_factory import graph, place_level_doc

from app.graph.behavioral import BehavioralGraph
from app.graph.triplets import MAX_TRIPLETS, encode_triplets
from app.maps.schema import NavMap
from app.text.vocab import UNK_ID
from app.translator.featurizer import Featurizer


@pytest.fixture
def g() -> BehavioralGraph:
    return graph(place_level_doc())


def strs(enc: object) -> list[str]:
    return [str(t) for t in enc.triplets]  # type: ignore[attr-defined]


def test_default_limit_is_the_papers() -> None:
    assert MAX_TRIPLETS == 300


def test_alphabetical_order_with_attributes(g: BehavioralGraph) -> None:
    enc = encode_triplets(g, "O-1")
    assert strs(enc) == sorted(strs(enc)) and len(enc.triplets) == 15 and enc.dropped == 0
    assert "C-1 cf[vase-l] C-1" in strs(enc) and "C-2 ior[lamp-r] R-1" in strs(enc)
    t = next(t for t in enc.triplets if t.behavior.startswith("cf[vase"))
    assert t.tokens == ("C-1", "cf[vase-l]", "C-1") and t.edge.landmarks[0].type == "vase"


def test_ordered_puts_the_starts_own_then_incoming_triplets_first(g: BehavioralGraph) -> None:
    enc = encode_triplets(g, "C-2", ordered=True)
    got = strs(enc)
    own = ["C-2 cf C-2", "C-2 iol K-1", "C-2 ior[lamp-r] R-1", "C-2 rt C-1"]
    into = ["C-1 lt C-2", "K-1 oor C-2", "R-1 ool C-2"]
    assert got[:4] == own and got[4:7] == into
    assert got[7:] == sorted(got[7:]) and set(got) == set(strs(encode_triplets(g, "C-2")))


def test_truncation_never_drops_the_starts_own_triplets(g: BehavioralGraph) -> None:
    for ordered in (False, True):
        enc = encode_triplets(g, "C-1", ordered=ordered, max_triplets=2)
        own = {str(t) for t in encode_triplets(g, "C-1").triplets if t.source == "C-1"}
        assert len(own) == 5
        assert set(strs(enc)) == own  # the limit is raised to keep all five
        assert enc.dropped == 10 and enc.truncated


def test_truncation_keeps_neighbourhood_before_the_rest(g: BehavioralGraph) -> None:
    enc = encode_triplets(g, "R-1", max_triplets=3)
    got = strs(enc)
    assert len(got) == 3 and enc.dropped == 12
    assert {"R-1 ool C-2", "C-2 ior[lamp-r] R-1"} <= set(got)
    assert got == sorted(got) and "C-1 cf[vase-l] C-1" in got  # filled up alphabetically
    ordered = encode_triplets(g, "R-1", ordered=True, max_triplets=3)
    assert strs(ordered)[:2] == ["R-1 ool C-2", "C-2 ior[lamp-r] R-1"]
    assert strs(ordered)[2] == "C-1 cf[vase-l] C-1"  # first of the rest, alphabetically


def test_unknown_start_is_rejected(g: BehavioralGraph) -> None:
    with pytest.raises(KeyError, match="Q-1"):
        encode_triplets(g, "Q-1")


def test_a_behavior_with_attributes_the_vocabulary_lacks_reads_as_the_behavior() -> None:
    """Trained on maps without landmarks, the paper's rows read ``cf[vase-l]`` as ``cf``,
    not as an unknown token; trained on maps with them, as its own token."""
    marked = NavMap.model_validate(place_level_doc())
    bare = marked.model_copy(update={"edges": [e.model_copy(update={"landmarks": []})
                                               for e in marked.edges]})
    g = BehavioralGraph(marked)
    for maps, expected in (({"m": bare}, "cf"), ({"m": marked}, "cf[vase-l]")):
        fz = Featurizer.build([], maps)
        item = fz.item(g, "O-1", "go out and turn left")
        row = next(i for i, t in enumerate(item.encoding.triplets) if t.behavior == "cf[vase-l]")
        assert item.triplet_ids[row, 1] == fz.graph_tokens.id(expected) != UNK_ID
