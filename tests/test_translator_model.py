"""The paper's model: batch layout, shapes, the mask, beam vs greedy, scheduled sampling."""

from __future__ import annotations

import pytest
import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence, pad_packed_sequence
from translator_fixture import featurized, small

from app.experiments.rows import MODELS as ROWS
from app.translator.batch import IGNORE, collate
from app.translator.decoding.constraints import OUTPUT_VOCAB, STOP, BehaviorConstraint, NoConstraint
from app.translator.decoding.search import BeamSearch, GreedySearch
from app.translator.models.interface import PlanModel, build_model
from app.translator.models.seq2plan import GO, BiGRU

V = len(OUTPUT_VOCAB)


def _model(row: str, seed: int = 0, **changes: object) -> tuple[nn.Module, object]:
    config = small(row, **changes)
    fz, items = featurized(config)
    torch.manual_seed(seed)
    return build_model(config, fz), collate(items)


def test_batch_edge_tensors_from_the_cached_index_match_the_edges() -> None:
    """collate reads each item's cached edge index; it must equal the edges' own ids."""
    _, items = featurized(small())
    batch = collate(items)
    gt = batch.gt
    for row, (g, enc) in enumerate(zip(batch.graphs, batch.encodings, strict=True)):
        n = len(enc.triplets)
        assert gt.src[row, :n].tolist() == [g.index[e.source] for e in enc.edges]
        assert gt.dst[row, :n].tolist() == [g.index[e.target] for e in enc.edges]
        assert gt.beh[row, :n].tolist() == [OUTPUT_VOCAB.index(e.behavior) for e in enc.edges]
        assert set(gt.beh[row, n:].tolist()) <= {-1}  # padding is no behavior
    again = collate(items)  # a second batch of the same items shares nothing mutable
    again.gt.src[0, 0] = 99
    assert collate(items).gt.src[0, 0].item() == gt.src[0, 0].item()


def test_batch_layout_matches_triplets_and_gold() -> None:
    fz, items = featurized(small())
    batch = collate(items)
    b, length, three = batch.triplets.shape
    assert (b, three) == (len(items), 3) and length == max(len(i.triplet_ids) for i in items)
    for row, enc in enumerate(batch.encodings):
        for e, t in enumerate(enc.triplets):  # edge e of row b is triplet e of row b
            assert batch.gt.edges[row][e] == t.edge
            ids = batch.triplets[row, e].tolist()
            assert ids == fz.graph_tokens.encode(t.tokens)
        gold = batch.gold[row]
        tb = batch.target_behaviors[row].tolist()
        n = len(gold.plan)
        assert [OUTPUT_VOCAB[i] for i in tb[:n]] == gold.behaviors and tb[n] == STOP
        assert all(x == IGNORE for x in tb[n + 1:])
        te = batch.target_edges[row].tolist()
        here = gold.start
        for step, col in zip(gold.plan, te[:n], strict=True):
            edge = enc.triplets[col - 1].edge
            assert (edge.source, edge.behavior, edge.target) == (here, *step)
            here = step.target
        assert te[n] == 0


@pytest.mark.parametrize("row", ["ours-mask", "ablation", "baseline"])
def test_forward_shapes_and_protocol(row: str) -> None:
    model, batch = _model(row)
    assert isinstance(model, PlanModel)
    logits, loss = model(batch)
    assert logits.shape == (batch.size, batch.target_behaviors.shape[1], V)
    assert loss.dim() == 0 and torch.isfinite(loss)
    loss.backward()
    decoded = model.decode(batch)
    memory = batch.triplet_lengths if ROWS[row].use_graph else batch.word_lengths
    for r, d in enumerate(decoded):
        assert all(len(a) == int(memory[r]) for a in d.attention)
        assert d.attends_to == ("triplets" if ROWS[row].use_graph else "words")


def test_bigru_equals_packed_bidirectional_gru() -> None:
    torch.manual_seed(0)
    mine = BiGRU(5, 4, groups=2)
    ref = nn.GRU(5, 4, batch_first=True, bidirectional=True)
    with torch.no_grad():
        for name in ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"):
            getattr(ref, name).copy_(getattr(mine.fwd, name))
            getattr(ref, name + "_reverse").copy_(getattr(mine.bwd, name))
    x = torch.randn(9, 7, 5)
    lengths = torch.tensor([7, 2, 4, 1, 3, 5, 6, 7, 2])
    out, final = mine(x, lengths)
    packed, h = ref(pack_padded_sequence(x, lengths, batch_first=True, enforce_sorted=False))
    ref_out, _ = pad_packed_sequence(packed, batch_first=True, total_length=7)
    assert torch.allclose(out, ref_out, atol=1e-6)
    assert torch.allclose(final, torch.cat([h[0], h[1]], dim=-1), atol=1e-6)


@pytest.mark.parametrize("beam", [1, 3])
def test_mask_keeps_every_plan_executable(beam: int) -> None:
    for seed in range(6):  # untrained models: the logits are arbitrary
        model, batch = _model("ours-mask", seed)
        for r, d in enumerate(model.decode(batch, beam_size=beam)):
            for plan in [d, *d.alternatives]:
                runs = batch.graphs[r].reachable_sets(batch.starts[r], plan.behaviors)[-1]
                assert runs and plan.valid, plan.behaviors


def test_without_mask_untrained_models_do_make_invalid_plans() -> None:
    invalid = 0
    for seed in range(6):
        model, batch = _model("ours-nomask", seed)
        invalid += sum(not d.valid for d in model.decode(batch))
    assert invalid > 0  # so that the masked test above could fail


@pytest.mark.parametrize("row", ["ours-mask-ordered", "ablation"])
def test_beam_of_one_equals_greedy(row: str) -> None:
    model, batch = _model(row, seed=3)
    model.eval()
    with torch.no_grad():
        rows = batch.size
        cons = (BehaviorConstraint.start(batch.gt, batch.starts) if ROWS[row].mask
                else NoConstraint(V, rows))
        greedy = GreedySearch().search(model.decoder.step, model._start(batch), cons,
                                       rows=rows, max_steps=8, start_token=GO)
        beam = BeamSearch(1).search(model.decoder.step, model._start(batch), cons,
                                    rows=rows, max_steps=8, start_token=GO)
    for g, b in zip(greedy, beam, strict=True):
        assert g[0].tokens == b[0].tokens
        assert g[0].score == pytest.approx(b[0].score, abs=1e-5)


def test_beam_alternatives_are_best_first_and_distinct() -> None:
    model, batch = _model("ours-mask", seed=1)
    for d in model.decode(batch, beam_size=4):
        scores = [d.score, *(a.score for a in d.alternatives)]
        assert scores == sorted(scores, reverse=True)
        plans = [tuple(d.behaviors), *(tuple(a.behaviors) for a in d.alternatives)]
        assert len(set(plans)) == len(plans)


def test_scheduled_sampling_is_seeded_and_changes_inputs() -> None:
    model, batch = _model("ours-mask")
    model.train()
    torch.manual_seed(0)
    a = model(batch, sampling_prob=1.0, generator=torch.Generator().manual_seed(5))[1]
    b = model(batch, sampling_prob=1.0, generator=torch.Generator().manual_seed(5))[1]
    c = model(batch, sampling_prob=0.0)[1]
    assert a.item() == b.item()
    assert a.item() != c.item()


def test_pretrained_word_vectors_are_used() -> None:
    config = small("ablation")
    fz, _ = featurized(config)
    vectors = torch.randn(len(fz.words), config.word_dim)
    model = build_model(config, fz, vectors)
    assert torch.equal(model.instruction.embed.weight.detach(), vectors)
