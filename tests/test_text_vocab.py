"""Vocabulary: ids, unknowns, specials, round trip, errors."""

from __future__ import annotations

import json

import pytest

from app.text.vocab import PAD_ID, UNK_ID, Vocab, VocabError


def test_build_orders_by_frequency_then_alphabet() -> None:
    v = Vocab.build([["b", "a", "c"], ["c", "a"], ["c"]])
    assert v.itos == ("<pad>", "<unk>", "c", "a", "b")


def test_min_freq_drops_rare_tokens() -> None:
    v = Vocab.build([["x", "y"], ["x"]], min_freq=2)
    assert v.itos == ("<pad>", "<unk>", "x")
    assert v.encode(["y"]) == [UNK_ID]


def test_specials_follow_pad_and_unk() -> None:
    v = Vocab.build([["go", "<sep>"]], specials=("<sep>", "<num>"))
    assert v.itos[:4] == ("<pad>", "<unk>", "<sep>", "<num>")
    assert v.itos.count("<sep>") == 1 and len(v) == 5


def test_encode_decode() -> None:
    v = Vocab.build([["turn", "left"]])
    ids = v.encode(["left", "turn", "zz"])
    assert ids == [2, 3, UNK_ID]  # equal counts: alphabetical, so "left" comes first
    assert v.decode(ids) == ["left", "turn", "<unk>"]
    assert v.decode([PAD_ID, 3], skip_pad=True) == ["turn"]


def test_decode_rejects_out_of_range() -> None:
    v = Vocab.build([["a"]])
    with pytest.raises(VocabError, match="id 7 is outside"):
        v.decode([7])


def test_json_round_trip() -> None:
    v = Vocab.build([["one", "two", "two"]], specials=("<s>",))
    w = Vocab.from_dict(json.loads(json.dumps(v.to_dict())))
    assert w == v and w.stoi == v.stoi


def test_from_dict_errors() -> None:
    with pytest.raises(VocabError, match="'tokens' list"):
        Vocab.from_dict({"words": []})
    with pytest.raises(VocabError, match="must start with"):
        Vocab.from_dict({"tokens": ["a", "b"]})
    with pytest.raises(VocabError, match="appears twice"):
        Vocab.from_dict({"tokens": ["<pad>", "<unk>", "a", "a"]})


def test_min_freq_must_be_positive() -> None:
    with pytest.raises(VocabError, match="min_freq"):
        Vocab.build([], min_freq=0)


def test_coverage() -> None:
    v = Vocab.build([["a", "b"]])
    assert v.coverage(["a", "b", "c", "d"]) == 0.5
    assert v.coverage([]) == 1.0
