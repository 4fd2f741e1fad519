"""The output mask of Eq. (8), batched over maps of different sizes."""

from __future__ import annotations

import torch
from map_factory import fine_grained_doc, graph, place_level_doc

from app.maps.schema import BEHAVIORS
from app.translator.batch import GraphTensors
from app.translator.decoding.constraints import (
    NEG_INF,
    OUTPUT_VOCAB,
    STOP,
    behavior_mask,
    edge_mask,
)


def allowed(mask_row: torch.Tensor) -> set[str]:
    return {OUTPUT_VOCAB[i] for i in mask_row.nonzero().flatten().tolist()}


def batch() -> GraphTensors:
    return GraphTensors.from_graphs([graph(place_level_doc()), graph(fine_grained_doc())])


def test_vocabulary_is_stop_then_the_twelve_behaviors() -> None:
    assert OUTPUT_VOCAB[STOP] == "<stop>" and STOP == 0
    assert OUTPUT_VOCAB[1:] == BEHAVIORS and len(OUTPUT_VOCAB) == 13
    assert -1e12 < NEG_INF < -1e6


def test_batch_is_padded_to_the_longest_map() -> None:
    gt = batch()
    assert gt.src.shape == gt.beh.shape == gt.dst.shape == (2, 15)
    assert (gt.beh[1, 5:] == -1).all() and (gt.beh[1, :5] >= 0).all()
    assert (gt.beh[0] >= 0).all()
    assert gt.num_nodes == 7


def test_mask_per_row_matches_the_graph() -> None:
    gt = batch()
    sets = gt.start_sets(["C-1", "C-1:0:E"])  # (2, 7)
    mask = behavior_mask(gt, sets)  # (2, 13)
    assert mask.shape == (2, len(OUTPUT_VOCAB))
    assert allowed(mask[0]) == {"<stop>", "cf", "iol", "ior", "lt"}
    assert allowed(mask[1]) == {"<stop>", "cf"}


def test_mask_over_a_set_of_nodes_is_the_union() -> None:
    gt = batch()
    sets = gt.start_sets(["O-2", "O-1"])
    sets[0, gt.node_index[0]["O-3"]] = True  # O-2 or O-3: the decoder is unsure which
    mask = behavior_mask(gt, sets)
    assert allowed(mask[0]) == {"<stop>", "oor", "ool"}
    assert allowed(mask[1]) == {"<stop>", "oor"}


def test_advance_follows_every_matching_edge_in_each_row() -> None:
    gt = batch()
    sets = gt.start_sets(["O-1", "O-1"])
    sets = gt.advance(sets, torch.tensor([OUTPUT_VOCAB.index("oor")] * 2))
    sets = gt.advance(sets, torch.tensor([OUTPUT_VOCAB.index("iol"), OUTPUT_VOCAB.index("cf")]))
    idx0 = {v: k for k, v in gt.node_index[0].items()}
    idx1 = {v: k for k, v in gt.node_index[1].items()}
    assert {idx0[i] for i in sets[0].nonzero().flatten().tolist()} == {"O-2", "O-3"}
    assert {idx1[i] for i in sets[1].nonzero().flatten().tolist()} == {"C-1:1:E"}


def test_stop_is_allowed_even_with_nothing_else() -> None:
    gt = batch()
    sets = gt.start_sets(["O-1", "O-1"])
    sets = gt.advance(sets, torch.tensor([OUTPUT_VOCAB.index("lt")] * 2))  # impossible
    assert not sets.any()
    mask = behavior_mask(gt, sets)
    assert mask[:, STOP].all() and mask.sum().item() == 2
    logits = torch.zeros(2, len(OUTPUT_VOCAB)).masked_fill(~mask, NEG_INF)
    probs = logits.softmax(-1)
    assert not probs.isnan().any() and torch.allclose(probs[:, STOP], torch.ones(2))


def test_edge_mask_points_at_outgoing_edges_and_stop() -> None:
    gt = batch()
    current = torch.tensor([gt.node_index[0]["C-2"], gt.node_index[1]["C-1:2:E"]])
    mask = edge_mask(gt, current)  # (2, 1 + 15)
    assert mask.shape == (2, 16) and mask[:, 0].all()
    chosen0 = [gt.edges[0][c - 1] for c in mask[0].nonzero().flatten().tolist() if c > 0]
    assert sorted((e.behavior, e.target) for e in chosen0) == [
        ("cf", "C-2"), ("iol", "K-1"), ("ior", "R-1"), ("rt", "C-1")]
    chosen1 = [gt.edges[1][c - 1] for c in mask[1].nonzero().flatten().tolist() if c > 0]
    assert [(e.behavior, e.target) for e in chosen1] == [("iol", "R-1")]
    assert not mask[1, 6:].any()  # padding columns are never allowed


def test_follow_moves_along_the_chosen_edge_or_stays_on_stop() -> None:
    gt = batch()
    current = torch.tensor([gt.node_index[0]["C-2"], gt.node_index[1]["C-1:2:E"]])
    col0 = 1 + next(i for i, e in enumerate(gt.edges[0]) if (e.source, e.behavior) ==
                    ("C-2", "ior"))
    nxt = gt.follow(current, torch.tensor([col0, 0]))
    assert nxt.tolist() == [gt.node_index[0]["R-1"], current[1].item()]
