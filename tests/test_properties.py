"""Property tests on random valid maps: notation round trip, mask vs execute, paths."""

from __future__ import annotations

from typing import Any

import torch
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from app.graph.behavioral import BehavioralGraph, PlanError
from app.graph.trace import count_paths, trace_behaviors
from app.maps.notation import format_triplets, map_from_triplets
from app.maps.schema import BEHAVIORS, LANDMARK_TYPES, NavMap
from app.maps.validate import validate_map
from app.translator.batch import GraphTensors
from app.translator.decoding.constraints import OUTPUT_VOCAB, STOP, behavior_mask

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
ROOM_PREFIXES = {"O": "office", "R": "room", "K": "kitchen", "B": "bathroom", "L": "lab"}
NAMED = {"office", "room", "lab"}
BETWEEN_CORRIDORS = ("lt", "rt", "sp", "chl", "chr", "chs")

landmarks = st.lists(st.builds(
    lambda t, s, c: {"type": t, "side": s, **({"count": c} if c else {})},
    st.sampled_from(LANDMARK_TYPES), st.sampled_from(["left", "right"]),
    st.none() | st.integers(2, 9)), max_size=2)


@st.composite
def map_docs(draw: st.DrawFn, fine: bool = False) -> dict[str, Any]:
    """A random valid map in the dataset's style; ``fine`` keeps one edge per (node, behavior)
    and no self-loops, so that the map is fine-grained."""
    corridors = [f"C-{i}" for i in range(draw(st.integers(1, 4)))]
    rooms = [f"{draw(st.sampled_from(sorted(ROOM_PREFIXES)))}-{i}"
             for i in range(draw(st.integers(1, 8)))]
    edges: list[dict[str, Any]] = []

    def add(src: str, beh: str, dst: str) -> None:
        edges.append({"source": src, "behavior": beh, "target": dst,
                      "landmarks": draw(landmarks)})

    for room in rooms:
        corridor = draw(st.sampled_from(corridors))
        for beh in sorted(draw(st.sets(st.sampled_from(["ool", "oor"]), min_size=1))):
            add(room, beh, corridor)
        for beh in sorted(draw(st.sets(st.sampled_from(["iol", "ior"])))):
            add(corridor, beh, room)
    if len(rooms) > 1 and draw(st.booleans()):
        a, b = draw(st.lists(st.sampled_from(rooms), min_size=2, max_size=2, unique=True))
        add(a, "oio", b)
    for corridor in corridors:
        if not fine and draw(st.booleans()):
            add(corridor, "cf", corridor)
    if len(corridors) > 1:
        pairs = st.tuples(st.sampled_from(corridors), st.sampled_from(BETWEEN_CORRIDORS),
                          st.sampled_from(corridors)).filter(lambda t: t[0] != t[2])
        for src, beh, dst in draw(st.lists(pairs, max_size=6, unique=True)):
            add(src, beh, dst)
    if fine:
        first: dict[tuple[str, str], dict[str, Any]] = {}
        for e in edges:
            first.setdefault((e["source"], e["behavior"]), e)
        edges = list(first.values())
    used = {e["source"] for e in edges} | {e["target"] for e in edges}
    nodes = []
    for node_id in sorted(used):
        kind = "corridor" if node_id.startswith("C-") else ROOM_PREFIXES[node_id[0]]
        node: dict[str, Any] = {"id": node_id, "type": kind}
        if kind in NAMED:
            node["name"] = f"{kind}-{node_id[2:]}"
        nodes.append(node)
    return {"id": "random", "nodes": nodes, "edges": edges}


def as_map(doc: dict[str, Any]) -> NavMap:
    report = validate_map(doc)
    assert report.ok, [str(p) for p in report.problems]
    assert report.map is not None
    return report.map


@SETTINGS
@given(map_docs())
def test_json_to_notation_to_map_round_trip(doc: dict[str, Any]) -> None:
    m = as_map(doc)
    back = map_from_triplets(m.id, format_triplets(m))
    assert {(n.id, n.type, n.name) for n in back.nodes} == {(n.id, n.type, n.name)
                                                             for n in m.nodes}
    assert sorted(back.edges, key=repr) == sorted(m.edges, key=repr)
    assert format_triplets(back) == format_triplets(m)
    again = as_map(m.model_dump(exclude_none=True))
    assert again == m


@st.composite
def walks(draw: st.DrawFn) -> tuple[NavMap, str, list[str], str | None]:
    """A map, a start, a walk choosing only behaviors the mask allows, and one it forbids."""
    m = as_map(draw(st.one_of(map_docs(), map_docs(fine=True))))
    g = BehavioralGraph(m)
    gt = GraphTensors.from_graphs([g])
    start = draw(st.sampled_from(g.node_ids))
    here = gt.start_sets([start])  # (1, N)
    behaviors: list[str] = []
    for _ in range(draw(st.integers(0, 7))):
        mask = behavior_mask(gt, here)[0]  # (V,)
        allowed = [OUTPUT_VOCAB[i] for i in mask.nonzero().flatten().tolist() if i != STOP]
        union = set().union(*(g.valid_behaviors(g.node_ids[i])
                              for i in here[0].nonzero().flatten().tolist()))
        assert set(allowed) == union  # the mask is exactly what the graph allows
        if not allowed:
            break
        choice = draw(st.sampled_from(allowed))
        behaviors.append(choice)
        here = gt.advance(here, torch.tensor([OUTPUT_VOCAB.index(choice)]))
    mask = behavior_mask(gt, here)[0]
    forbidden = [b for b in BEHAVIORS if not mask[OUTPUT_VOCAB.index(b)]]
    return m, start, behaviors, draw(st.sampled_from(forbidden)) if forbidden else None


@SETTINGS
@given(walks())
def test_behaviors_the_mask_allows_always_execute(walk: tuple[NavMap, str, list[str],
                                                              str | None]) -> None:
    m, start, behaviors, _ = walk
    g = BehavioralGraph(m)
    paths = g.paths(start, behaviors)
    assert paths
    for path in paths[:20]:
        assert g.execute(start, g.steps_from_path(behaviors, path)) == path
    assert trace_behaviors(g, start, behaviors)[-1]


@SETTINGS
@given(walks())
def test_a_behavior_the_mask_forbids_never_executes(walk: tuple[NavMap, str, list[str],
                                                                str | None]) -> None:
    m, start, behaviors, forbidden = walk
    assume(forbidden is not None)
    assert forbidden is not None
    g = BehavioralGraph(m)
    plan = [*behaviors, forbidden]
    assert g.paths(start, plan) == [] and count_paths(g, start, plan) == 0
    try:
        trace_behaviors(g, start, plan)
    except PlanError as err:
        assert err.index == len(behaviors)
    else:
        raise AssertionError(f"{forbidden!r} executed after {behaviors}")
    prefix = g.steps_from_path(behaviors, g.paths(start, behaviors)[0])
    for target in g.node_ids:  # whichever node it claims to reach
        try:
            g.execute(start, [*prefix, (forbidden, target)])
        except PlanError as err:
            assert err.index == len(behaviors)
        else:
            raise AssertionError(f"{forbidden!r} to {target} executed")


@SETTINGS
@given(st.one_of(map_docs(), map_docs(fine=True)), st.data())
def test_paths_agree_with_reachable_sets(doc: dict[str, Any], data: st.DataObject) -> None:
    m = as_map(doc)
    g = BehavioralGraph(m)
    start = data.draw(st.sampled_from(g.node_ids))
    seq = data.draw(st.lists(st.sampled_from(BEHAVIORS), max_size=6))
    sets = g.reachable_sets(start, seq)
    total = count_paths(g, start, seq)
    paths = g.paths(start, seq, limit=total + 1)
    assert len(paths) == total
    assert {p[-1] for p in paths} == set(sets[-1])
    for p in paths:
        assert all(node in sets[t] for t, node in enumerate(p))
        assert g.execute(start, g.steps_from_path(seq, p)) == p


@SETTINGS
@given(map_docs(fine=True), st.data())
def test_fine_grained_maps_have_at_most_one_path(doc: dict[str, Any],
                                                 data: st.DataObject) -> None:
    report = validate_map(doc)
    assert report.ok and report.granularity == "fine-grained"
    assert report.map is not None
    g = BehavioralGraph(report.map)
    start = data.draw(st.sampled_from(g.node_ids))
    seq = data.draw(st.lists(st.sampled_from(BEHAVIORS), max_size=6))
    assert len(g.paths(start, seq)) == (1 if g.reachable_sets(start, seq)[-1] else 0)


@SETTINGS
@given(st.lists(map_docs(), min_size=2, max_size=3), st.data())
def test_batched_mask_matches_each_map(docs: list[dict[str, Any]], data: st.DataObject) -> None:
    graphs = [BehavioralGraph(as_map(d)) for d in docs]
    gt = GraphTensors.from_graphs(graphs)
    starts = [data.draw(st.sampled_from(g.node_ids)) for g in graphs]
    mask = behavior_mask(gt, gt.start_sets(starts))  # (B, V)
    for row, (g, s) in enumerate(zip(graphs, starts, strict=True)):
        got = {OUTPUT_VOCAB[i] for i in mask[row].nonzero().flatten().tolist()}
        assert got == {"<stop>", *g.valid_behaviors(s)}
