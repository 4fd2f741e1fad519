"""cf-run tokens: gold targets, the allowed set at a node, and expansion back to edges."""

from __future__ import annotations

import torch
from map_factory import place_level_doc

from app.graph.behavioral import BehavioralGraph
from app.graph.triplets import encode_triplets
from app.maps.schema import NavMap
from app.translator.batch import GraphTensors
from app.translator.decoding.constraints import RunConstraint, run_targets, self_loops
from app.translator.decoding.runtokens import expand, split_token, token


def _setup() -> tuple[GraphTensors, list[str]]:
    graph = BehavioralGraph(NavMap.model_validate(place_level_doc()))
    enc = encode_triplets(graph, "O-1")
    gt = GraphTensors.from_graphs([graph], edges=[[t.edge for t in enc.triplets]])
    return gt, [str(t) for t in enc.triplets]


def test_loops_before_an_edge_become_one_token() -> None:
    gt, names = _setup()
    loop, door = names.index("C-1 cf[vase-l] C-1"), names.index("C-1 iol O-3")
    out_edge = names.index("O-1 oor C-1")
    gold = torch.tensor([[1 + out_edge, 1 + loop, 1 + loop, 1 + door, 0]])
    targets = run_targets(gold, self_loops(gt)[0])
    assert targets.tolist() == [[token(edge=out_edge, run=0), token(edge=door, run=2), 0]]


def test_allowed_tokens_never_take_a_loop_edge_and_runs_need_a_loop() -> None:
    gt, names = _setup()
    c = RunConstraint.start(gt, ["O-1"])
    allowed = c.allowed()[0].nonzero().flatten().tolist()
    assert {split_token(t)[1] for t in allowed if t} == {0}  # offices have no cf loop
    c = c.advance(torch.tensor([token(edge=names.index("O-1 oor C-1"), run=0)]))
    pairs = {split_token(t) for t in c.allowed()[0].nonzero().flatten().tolist() if t}
    loop = names.index("C-1 cf[vase-l] C-1")
    assert all(edge != loop for edge, _ in pairs)
    assert (names.index("C-1 iol O-3"), 5) in pairs


def test_expand_spells_out_the_loops() -> None:
    graph = BehavioralGraph(NavMap.model_validate(place_level_doc()))
    enc = encode_triplets(graph, "O-1")
    names = [str(t) for t in enc.triplets]
    toks = [token(edge=names.index("O-1 oor C-1"), run=0),
            token(edge=names.index("C-1 lt C-2"), run=3)]
    idx = expand(toks, enc, "O-1")
    assert [enc.triplets[i].edge.behavior for i in idx] == ["oor", "cf", "cf", "cf", "lt"]
