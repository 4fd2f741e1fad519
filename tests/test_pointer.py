"""The edge-pointer model: valid plans by construction, exact paths, beam search, learning."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
from map_factory import place_level_doc

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph, Step
from app.maps.schema import NavMap
from app.translator.batch import collate
from app.translator.config import ModelConfig
from app.translator.featurizer import Featurizer
from app.translator.models.interface import build_model

CONFIG = ModelConfig(decoder="edge", hidden=16, word_dim=12, dropout=0.0,
                     scheduled_sampling=False, max_decode_steps=8)


def _examples(navmap: NavMap) -> list[Example]:
    plans = [
        ("exit to the left and enter the first office on your left",
         "O-1", [("ool", "C-1"), ("iol", "O-2")]),
        ("go out right, walk past the vase and take the second office on the left",
         "O-1", [("oor", "C-1"), ("cf", "C-1"), ("iol", "O-3")]),
        ("leave, turn left at the end and go into room 1 on the right",
         "O-1", [("oor", "C-1"), ("lt", "C-2"), ("ior", "R-1")]),
    ]
    out = []
    for i, (text, start, steps) in enumerate(plans):
        plan = tuple(Step(b, t) for b, t in steps)
        BehavioralGraph(navmap).execute(start, plan)
        out.append(Example("fixture", i, navmap.id, start, text, plan))
    return out


@pytest.fixture(params=["edges", "cf-runs", "routes"])
def setup(request: pytest.FixtureRequest
          ) -> tuple[torch.nn.Module, Featurizer, list[Example], dict[str, NavMap]]:
    navmap = NavMap.model_validate(place_level_doc())
    maps = {navmap.id: navmap}
    examples = _examples(navmap)
    featurizer = Featurizer.build(examples, maps, max_triplets=300)
    torch.manual_seed(0)
    config = replace(CONFIG, cf_runs=request.param != "edges",
                     route_memory=request.param == "routes")
    model = build_model(config, featurizer)
    if config.route_memory:  # each route twice: leaving one out still leaves it known
        model.learn_routes(examples * 2, maps)
    return model, featurizer, examples, maps


def test_forward_gives_logits_over_stop_and_every_triplet(setup) -> None:
    model, featurizer, examples, maps = setup
    batch = collate(featurizer.items(examples, maps))
    logits, loss = model(batch)
    per_edge = 6 if model.config.cf_runs else 1  # cf-run tokens: 0..5 loops, then the edge
    assert logits.shape == (3, 4, 1 + per_edge * batch.triplets.shape[1])
    assert torch.isfinite(loss) and loss.item() > 0


def test_untrained_model_still_only_decodes_executable_plans(setup) -> None:
    model, featurizer, examples, maps = setup
    graph = BehavioralGraph(next(iter(maps.values())))
    for beam in (1, 3):
        for d in model.eval().decode(collate(featurizer.items(examples, maps)), beam_size=beam):
            assert d.path is not None
            assert graph.execute("O-1", list(zip(d.behaviors, d.path[1:], strict=True))) == d.path
            assert d.end_nodes == frozenset([d.path[-1]])
            assert len(d.behaviors) <= len(d.attention) <= len(d.behaviors) + 1


def test_cached_graph_encoding_gives_the_same_plans(setup) -> None:
    model, featurizer, examples, maps = setup
    model.eval()
    batch = collate(featurizer.items(examples, maps))
    plain = model.decode(batch)
    cached = model.decode(batch, graph_encoding=model.encode_graph(batch))
    assert [d.behaviors for d in plain] == [d.behaviors for d in cached]


def test_a_few_steps_of_training_fit_the_fixture(setup) -> None:
    model, featurizer, examples, maps = setup
    batch = collate(featurizer.items(examples, maps))
    optim = torch.optim.Adam(model.parameters(), lr=0.02)
    model.train()
    for _ in range(60):
        _, loss = model(batch)
        optim.zero_grad()
        loss.backward()
        optim.step()
    decoded = model.eval().decode(batch)
    assert [d.behaviors for d in decoded] == [ex.behaviors for ex in examples]
    assert [d.path[-1] for d in decoded if d.path] == [ex.goal for ex in examples]


def test_beam_alternatives_are_distinct_and_sorted(setup) -> None:
    model, featurizer, examples, maps = setup
    d = model.eval().decode(collate(featurizer.items(examples[:1], maps)), beam_size=4)[0]
    plans = [tuple(d.edges or [])] + [tuple(a.edges or []) for a in d.alternatives]
    assert len(set(plans)) == len(plans)
    scores = [d.score] + [a.score for a in d.alternatives]
    assert scores == sorted(scores, reverse=True)


def test_map_memory_knows_only_the_maps_it_trained_on(setup) -> None:
    model, featurizer, examples, maps = setup
    batch = collate(featurizer.items(examples, maps))
    graph = batch.graphs[0]
    assert not model.knows_map(graph)
    model.train()
    model(batch)
    assert model.knows_map(graph)
    doc = place_level_doc()
    doc["edges"] = doc["edges"][:-1]
    other = BehavioralGraph(NavMap.model_validate(doc))
    assert not model.knows_map(other)


def test_memory_changes_encodings_of_seen_maps_unless_it_is_off(setup) -> None:
    model, featurizer, examples, maps = setup
    batch = collate(featurizer.items(examples, maps))
    model.train()
    model(batch)  # the map is now seen
    model.eval()
    table = next(m for m in model.modules() if hasattr(m, "memory_embed")).memory_embed
    with torch.no_grad():
        table.weight[1:].normal_()  # slot 0 is "no memory"
        with_memory = model.encode_graph(batch)
        model.memory_dropout = 1.0
        without = model.encode_graph(batch)
        table.weight[1:].normal_()
        assert torch.equal(without, model.encode_graph(batch))  # the table is not read
    assert not torch.allclose(with_memory, without)


def test_an_edge_layer_is_its_columns_applied_per_node_then_gathered() -> None:
    """The edge encoder applies a layer over [source, behavior, target] by projecting the
    node states and the behavior table first: the same vectors as the layer over each
    edge's concatenation, padding rows included."""
    from app.translator.models.edge_encoder import EdgeIndex

    torch.manual_seed(3)
    b, n, lanes, h = 2, 7, 11, 16
    layer, behaviors = torch.nn.Linear(3 * h, h), torch.nn.Embedding(12, h)
    node = torch.randn(b, n, h)
    src, dst = torch.randint(0, n, (b, lanes)), torch.randint(0, n, (b, lanes))
    beh = torch.randint(0, 12, (b, lanes))
    edges = EdgeIndex(beh, src[..., None].expand(-1, -1, h), dst[..., None].expand(-1, -1, h), h)
    per_edge = layer(torch.cat([node.gather(1, edges.src), behaviors(beh),
                                node.gather(1, edges.dst)], -1))
    with torch.no_grad():
        assert torch.allclose(edges.linear(layer, node, behaviors), per_edge, atol=1e-6)
