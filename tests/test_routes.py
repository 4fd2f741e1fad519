"""The route memory: cf counts between a corridor's entry and exit edges, from training routes."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
from map_factory import place_level_doc

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph, Step
from app.maps.schema import NavMap, Route
from app.translator.batch import collate
from app.translator.config import ConfigError, ModelConfig, TrainConfig
from app.translator.decoding.constraints import NEG_INF
from app.translator.decoding.runtokens import MAX_RUN, RUN_CHOICES, token
from app.translator.featurizer import Featurizer
from app.translator.models.interface import build_model
from app.translator.models.mapkeys import map_key
from app.translator.models.routes import (
    RouteTable,
    driven_counts,
    entry_of_start,
    route_key,
    run_pairs,
)
from app.translator.plans import route_warnings
from app.translator.store.folder import load_model, save_model

NAVMAP = NavMap.model_validate(place_level_doc())
GRAPH = BehavioralGraph(NAVMAP)
KEY = map_key(GRAPH)
CONFIG = ModelConfig(decoder="edge", hidden=16, word_dim=12, dropout=0.0, cf_runs=True,
                     route_memory=True, scheduled_sampling=False, max_decode_steps=8)


def _example(line: int, start: str, steps: list[tuple[str, str]], text: str = "go") -> Example:
    plan = tuple(Step(b, t) for b, t in steps)
    GRAPH.execute(start, plan)
    return Example("fixture", line, NAVMAP.id, start, text, plan)


TWO_LOOPS = [("oor", "C-1"), ("cf", "C-1"), ("cf", "C-1"), ("iol", "O-3")]
EXAMPLES = [
    _example(0, "O-1", TWO_LOOPS, "go out right and take the third door on the left"),
    _example(1, "O-1", TWO_LOOPS, "right, then the office three doors down on the left"),
    _example(2, "O-1", [("ool", "C-1"), ("iol", "O-2")], "left and the first office"),
    _example(3, "O-1", [("oor", "C-1"), ("lt", "C-2"), ("cf", "C-2"), ("ior", "R-1")],
             "right, left at the end, then the room on the right"),
]


def _table(examples: list[Example] = EXAMPLES) -> RouteTable:
    return RouteTable.build(examples, {NAVMAP.id: GRAPH}, {NAVMAP.id: KEY})


def test_run_pairs_counts_loops_between_entry_and_exit_also_zero_and_from_the_start() -> None:
    plan = [Step("cf", "C-1"), Step("lt", "C-2"), Step("ior", "R-1")]
    assert run_pairs("C-1", plan, corridors={"C-1", "C-2"}) == [
        (entry_of_start("C-1"), "C-1 lt C-2", 1), ("C-1 lt C-2", "C-2 ior R-1", 0)]
    assert run_pairs("O-1", [Step("oor", "C-1")], corridors={"C-1"}) == []  # no exit yet


def test_build_counts_support_and_drops_keys_whose_counts_disagree() -> None:
    table = _table()
    key = route_key(KEY, "O-1 oor C-1", "C-1 iol O-3")
    assert table.counts[key] == 2 and table.support[key] == 2
    odd = _example(4, "O-1", [("oor", "C-1"), ("cf", "C-1"), ("iol", "O-3")])
    assert key not in _table([*EXAMPLES, odd]).counts


def test_leaving_an_example_out_forgets_only_what_no_other_example_taught() -> None:
    table = _table()
    shared = route_key(KEY, "O-1 oor C-1", "C-1 iol O-3")
    only_mine = route_key(KEY, "O-1 ool C-1", "C-1 iol O-2")
    assert shared not in table.own_keys(EXAMPLES[0], GRAPH, KEY)
    assert table.own_keys(EXAMPLES[2], GRAPH, KEY) == {only_mine}


def test_known_matrix_holds_one_plus_the_count_at_entry_and_exit_and_nothing_else() -> None:
    featurizer = Featurizer.build(EXAMPLES, {NAVMAP.id: NAVMAP})
    encoding = featurizer.encoding(GRAPH, "O-1")
    names = [" ".join((t.edge.source, t.edge.behavior, t.edge.target))
             for t in encoding.triplets]
    known = _table().known(GRAPH, encoding, "O-1", KEY)
    entry, exit_ = names.index("O-1 oor C-1"), names.index("C-1 iol O-3")
    assert known.matrix[1 + entry, exit_] == 3
    assert known.matrix[1 + names.index("C-1 lt C-2"), names.index("C-2 ior R-1")] == 2
    assert int((known.matrix > 0).sum()) == 4  # the four (entry, exit) pairs of the routes
    loop = names.index("C-1 cf C-1")
    assert not known.matrix[:, loop].any()
    left_out = known.without({route_key(KEY, "O-1 oor C-1", "C-1 iol O-3")})
    assert left_out[1 + entry, exit_] == 0 and known.matrix[1 + entry, exit_] == 3
    assert not _table().known(GRAPH, encoding, "O-1", KEY + 1).matrix.any()  # another map


def test_arrays_round_trip_and_capacity_is_checked() -> None:
    table = _table()
    back = RouteTable.from_arrays(*table.to_arrays(64))
    assert back.counts == table.counts and back.support == table.support
    with pytest.raises(ValueError, match="route memory holds 2"):
        table.to_arrays(2)


def test_route_memory_needs_the_cf_run_decoder() -> None:
    with pytest.raises(ConfigError, match="route_memory"):
        replace(CONFIG, cf_runs=False)


def _model() -> tuple[torch.nn.Module, Featurizer]:
    featurizer = Featurizer.build(EXAMPLES, {NAVMAP.id: NAVMAP})
    torch.manual_seed(0)
    model = build_model(CONFIG, featurizer)
    assert model.learn_routes(EXAMPLES, {NAVMAP.id: NAVMAP}) == 4
    return model, featurizer


def _run_logits_after(model: torch.nn.Module, featurizer: Featurizer, entry: str
                      ) -> tuple[torch.Tensor, list[str]]:
    """Logits ``(L, K)`` of the second step, once the edge ``entry`` (no loops) was taken."""
    batch = collate(featurizer.items(EXAMPLES[:1], {NAVMAP.id: NAVMAP}))
    names = [" ".join((t.edge.source, t.edge.behavior, t.edge.target))
             for t in batch.encodings[0].triplets]
    with torch.no_grad():
        state = model.initial_state(batch)
        _, _, state = model.step(state, torch.zeros(1, dtype=torch.long))
        prev = torch.tensor([token(edge=names.index(entry), run=0)])
        logits, _, _ = model.step(state, prev)
    return logits[0, 1:].reshape(len(names), RUN_CHOICES), names


def test_a_known_count_is_the_only_count_the_model_can_choose_for_that_exit() -> None:
    model, featurizer = _model()
    model.eval()
    pairs, names = _run_logits_after(model, featurizer, "O-1 oor C-1")
    known = pairs[names.index("C-1 iol O-3")]
    assert int(known.argmax()) == 2 and (known[torch.arange(RUN_CHOICES) != 2] < NEG_INF / 2).all()
    unknown = pairs[names.index("C-1 iol O-2")]  # never taken after oor: any count is open
    assert (unknown > NEG_INF / 2).all()


def test_a_map_whose_structure_changed_gets_no_known_counts() -> None:
    model, featurizer = _model()
    model.eval()
    doc = place_level_doc()
    doc["edges"] = doc["edges"][:-1]
    other = NavMap.model_validate(doc)
    batch = featurizer.batch([(other, "O-1", "go out right")])
    assert not model.routes.known(batch, torch.ones(1, dtype=torch.bool)).any()


def test_the_route_memory_survives_the_model_store(tmp_path) -> None:
    model, featurizer = _model()
    save_model(tmp_path / "m", model, featurizer, CONFIG, TrainConfig(), name="m")
    loaded, _, _ = load_model(tmp_path / "m")
    assert loaded.routes.table().counts == model.routes.table().counts
    assert loaded.routes.table().support == model.routes.table().support


# --- routes driven on the map itself ------------------------------------------------


def _driven(*plans: str) -> NavMap:
    return NAVMAP.model_copy(update={"routes": [Route(plan=p) for p in plans]})


def test_a_maps_driven_routes_give_known_counts_without_any_training() -> None:
    navmap = _driven("O-1 oor C-1 cf C-1 cf C-1 cf C-1 iol O-3", "O-1 ool C-1 iol O-2")
    graph = BehavioralGraph(navmap)
    key = map_key(graph)
    assert driven_counts(graph, key) == {route_key(KEY, "O-1 oor C-1", "C-1 iol O-3"): 3,
                                         route_key(KEY, "O-1 ool C-1", "C-1 iol O-2"): 0}
    featurizer = Featurizer.build(EXAMPLES, {NAVMAP.id: NAVMAP})
    encoding = featurizer.encoding(graph, "O-1")
    names = [" ".join((t.edge.source, t.edge.behavior, t.edge.target))
             for t in encoding.triplets]
    known = RouteTable().known(graph, encoding, "O-1", key).matrix  # an empty memory
    assert known[1 + names.index("O-1 oor C-1"), names.index("C-1 iol O-3")] == 1 + 3
    assert known[1 + names.index("O-1 ool C-1"), names.index("C-1 iol O-2")] == 1 + 0
    assert int((known > 0).sum()) == 2


def test_driven_routes_win_over_training_and_disagreeing_routes_say_nothing() -> None:
    table = _table()  # training taught 2 loops between oor and iol O-3
    featurizer = Featurizer.build(EXAMPLES, {NAVMAP.id: NAVMAP})
    pair = ("O-1 oor C-1", "C-1 iol O-3")

    def cell(navmap: NavMap) -> int:
        graph = BehavioralGraph(navmap)
        encoding = featurizer.encoding(graph, "O-1")
        names = [" ".join((t.edge.source, t.edge.behavior, t.edge.target))
                 for t in encoding.triplets]
        matrix = table.known(graph, encoding, "O-1", map_key(graph)).matrix
        return int(matrix[1 + names.index(pair[0]), names.index(pair[1])])

    assert cell(NAVMAP) == 1 + 2
    assert cell(_driven("O-1 oor C-1 cf C-1 iol O-3")) == 1 + 1
    disagree = _driven("O-1 oor C-1 cf C-1 iol O-3", "O-1 oor C-1 iol O-3")
    assert not driven_counts(BehavioralGraph(disagree), KEY)
    assert cell(disagree) == 1 + 2  # no driven count: training's stands


def test_known_counts_follow_the_maps_routes_with_no_stale_cache() -> None:
    model, featurizer = _model()
    model.eval()
    for loops in (0, 4, 1):  # the same (map, start) again with other routes: no stale cache
        navmap = _driven(f"O-1 oor C-1{' cf C-1' * loops} iol O-3")
        batch = featurizer.batch([(navmap, "O-1", "go out right")])
        known = model.routes.known(batch, None)[0]
        names = [" ".join((t.edge.source, t.edge.behavior, t.edge.target))
                 for t in batch.encodings[0].triplets]
        assert known[1 + names.index("O-1 oor C-1"), names.index("C-1 iol O-3")] == 1 + loops


def test_a_driven_count_longer_than_the_memory_reads_is_left_unknown_and_warned() -> None:
    """Six cf steps between two edges: the count has no embedding (the longest is
    MAX_RUN), so it is unknown to the model, which plans it itself, and the plan warns."""
    six = "O-1 oor " + "C-1 cf " * (MAX_RUN + 1) + "C-1 iol O-3"
    navmap = _driven(six, "O-1 ool C-1 iol O-2")
    graph = BehavioralGraph(navmap)
    model, featurizer = _model()
    model.eval()
    batch = featurizer.batch([(navmap, "O-1", "go out right and take the door on the left")])
    known = model.routes.known(batch, torch.ones(1, dtype=torch.bool))
    names = [" ".join((t.edge.source, t.edge.behavior, t.edge.target))
             for t in batch.encodings[0].triplets]
    assert known[0, 1 + names.index("O-1 oor C-1"), names.index("C-1 iol O-3")] == 0
    assert known[0, 1 + names.index("O-1 ool C-1"), names.index("C-1 iol O-2")] == 1 + 0
    for beam in (1, 4):  # before, the count indexed past the embedding in every search
        assert model.decode(batch, beam_size=beam)[0].path[0] == "O-1"
    assert route_warnings(navmap, True) == [
        f"routes[0] drives {MAX_RUN + 1} cf steps between O-1 oor C-1 and C-1 iol O-3, more "
        f"than the {MAX_RUN} the route memory reads; the model plans that count itself"]
    assert route_warnings(_driven("O-1 ool C-1 iol O-2"), True) == []
    assert graph.execute("O-1", [Step(b, t) for b, t in zip(six.split()[1::2],
                                                             six.split()[2::2], strict=True)])
