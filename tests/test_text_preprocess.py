"""Preprocessing: tokenizing, splitting, spelling, lemmas, truncation, saving."""

from __future__ import annotations

import json
import time

import pytest

from app.data.dataset import DEFAULT_DATA_DIR
from app.text.preprocess import (
    DOMAIN_WORDS,
    PreprocessConfig,
    PreprocessError,
    Preprocessor,
    build_protected_vocab,
    tokenize,
)
from app.text.spelling import SpellingCorrector, edit_kind, lemmatize, osa_distance


def test_tokenize_lowercases_and_keeps_sentence_punctuation() -> None:
    assert tokenize("Exit the LAB. Then, turn Right!") == [
        "exit", "the", "lab", ".", "then", ",", "turn", "right", "."]


def test_tokenize_maps_semicolons_and_ampersands() -> None:
    assert tokenize("pass a lamp & a vase; stop") == [
        "pass", "a", "lamp", "and", "a", "vase", ",", "stop"]


def test_tokenize_without_punctuation_still_keeps_and() -> None:
    assert tokenize("lamp & vase.", punctuation=False) == ["lamp", "and", "vase"]


def test_split_alnum_separates_names_from_numbers() -> None:
    assert tokenize("office12 o12 12b room-4") == [
        "office", "12", "o", "12", "12", "b", "room", "4"]


def test_split_alnum_keeps_digit_ordinals_whole() -> None:
    assert tokenize("the 3rd door, 11th lab") == ["the", "3rd", "door", ",", "11th", "lab"]


def test_split_alnum_off_keeps_runs() -> None:
    assert tokenize("office12", split_alnum=False) == ["office12"]


def test_tokenize_rejects_non_strings() -> None:
    with pytest.raises(PreprocessError, match="must be a string"):
        tokenize(12)  # type: ignore[arg-type]


def test_quotes_and_brackets_are_separators() -> None:
    assert tokenize('the "big" (red) door') == ["the", "big", "red", "door"]


def test_ordinals_become_words() -> None:
    p = Preprocessor(PreprocessConfig(spellcheck=False, lemmatize=False))
    assert p.tokens("the 1st and 2nd and 20th and 21st") == [
        "the", "first", "and", "second", "and", "twentieth", "and", "21st"]


def test_lemmatize_prefers_nouns_and_keeps_left() -> None:
    assert lemmatize("lamps") == "lamp"
    assert lemmatize("turned") == "turn"
    assert lemmatize("turning") == "turn"
    assert lemmatize("left") == "left"
    assert lemmatize("zzzq") == "zzzq"


def test_domain_words_are_not_lemmatized() -> None:
    p = Preprocessor(PreprocessConfig(spellcheck=False))
    assert p.tokens("turn left past the lamps") == ["turn", "left", "past", "the", "lamp"]
    assert "left" in DOMAIN_WORDS and "kitchen" in DOMAIN_WORDS and "third" in DOMAIN_WORDS


def test_spelling_fixes_rare_typos_towards_domain_words() -> None:
    p = Preprocessor(PreprocessConfig(lemmatize=False))
    assert p.tokens("trun lfet into the kitchn") == ["turn", "left", "into", "the", "kitchen"]


def test_spelling_leaves_dictionary_words_and_numbers() -> None:
    p = Preprocessor(PreprocessConfig(lemmatize=False))
    assert p.tokens("walk past 12 chairs") == ["walk", "past", "12", "chairs"]


def test_protected_frequent_tokens_are_never_corrected() -> None:
    texts = ["go thru the coridor", "thru the coridor", "thru coridor again"]
    protected = build_protected_vocab(texts, min_count=3)
    assert protected == {"coridor": 3, "thru": 3}
    p = Preprocessor(PreprocessConfig(lemmatize=False), protected)
    assert p.tokens("thru the coridor") == ["thru", "the", "coridor"]
    assert Preprocessor(PreprocessConfig(lemmatize=False)).tokens("coridor") == ["corridor"]


def test_run_together_words_are_split() -> None:
    c = SpellingCorrector({"turn": 10, "left": 10, "the": 50, "it": 2, "he": 1})
    assert c.correct("turnleft") == "turn left"
    assert c.correct("ithe") == "the"  # "it he" loses: its rarer half is rarer than "the"


def test_short_unknown_tokens_are_kept() -> None:
    c = SpellingCorrector({"left": 1})
    assert c.correct("qz") == "qz"
    assert c.correct("xqzvw") == "xqzvw"


def test_corrections_are_cached_and_saved() -> None:
    p = Preprocessor(PreprocessConfig(lemmatize=False))
    assert p.tokens("coridor") == ["corridor"]
    assert p.corrections == {"coridor": "corridor"}
    saved = json.loads(json.dumps(p.to_dict()))
    q = Preprocessor.from_dict(saved)
    assert q._corrector is None
    assert q.tokens("coridor") == ["corridor"]
    assert q._corrector is None  # answered from the saved cache, no dictionary loaded


def test_lemmas_are_saved_and_answer_without_lemminflect(monkeypatch) -> None:
    p = Preprocessor(PreprocessConfig(spellcheck=False))
    assert p.tokens("walked past doors") == ["walk", "past", "door"]
    saved = json.loads(json.dumps(p.to_dict()))
    assert saved["lemmas"]["doors"] == "door"

    def no_tables(word: str) -> str:
        raise AssertionError(f"lemminflect asked for {word!r}")

    monkeypatch.setattr("app.text.preprocess.lemmatize", no_tables)
    assert Preprocessor.from_dict(saved).tokens("doors walked") == ["door", "walk"]
    with pytest.raises(AssertionError, match="shelves"):
        Preprocessor.from_dict(saved).tokens("shelves")


def test_truncation_reports_original_length() -> None:
    p = Preprocessor(PreprocessConfig(max_words=3, spellcheck=False))
    r = p.process("go left then right now")
    assert r.tokens == ["go", "left", "then"]
    assert r.truncated is True and r.original_length == 5
    assert p.process("go left").truncated is False


def test_truncation_counts_words_not_punctuation() -> None:
    p = Preprocessor(PreprocessConfig(max_words=2, spellcheck=False))
    r = p.process("go, left. then")
    assert r.tokens == ["go", ",", "left", "."]
    assert r.truncated is True and r.original_length == 5
    assert p.process("go, left.").truncated is False


def test_config_round_trip_and_errors() -> None:
    cfg = PreprocessConfig(spellcheck=False, max_words=20)
    assert PreprocessConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(PreprocessError, match="unknown preprocessing setting"):
        PreprocessConfig.from_dict({"stem": True})
    with pytest.raises(PreprocessError, match="max_words"):
        PreprocessConfig(max_words=0)


def test_from_dict_rejects_broken_data() -> None:
    with pytest.raises(PreprocessError, match="lacks"):
        Preprocessor.from_dict({})
    with pytest.raises(PreprocessError, match="corrections"):
        Preprocessor.from_dict({"config": {}, "corrections": {"a": 1}})
    with pytest.raises(PreprocessError, match="lemmas"):
        Preprocessor.from_dict({"config": {}, "lemmas": ["a"]})
    with pytest.raises(PreprocessError, match="protected"):
        Preprocessor(None, {"left": -1})


def test_deterministic_across_instances() -> None:
    text = "Exit ofice, go stright and tunr rigth at the 2nd corrdor"
    a = Preprocessor().tokens(text)
    b = Preprocessor().tokens(text)
    assert a == b
    assert a == ["exit", "office", ",", "go", "straight", "and", "turn", "right", "at", "the",
                 "second", "corridor"]


def test_osa_and_edit_kind() -> None:
    assert osa_distance("abc", "acb") == 1
    assert osa_distance("kitten", "sitting") == 3
    assert [edit_kind("hlal", "hall"), edit_kind("hal", "hall"), edit_kind("hell", "hall"),
            edit_kind("halll", "hall")] == [0, 1, 2, 3]


def test_whole_dataset_preprocesses_quickly() -> None:
    if not (DEFAULT_DATA_DIR / "train.instruction").exists():
        pytest.skip(f"dataset not found at {DEFAULT_DATA_DIR}")
    texts = (DEFAULT_DATA_DIR / "train.instruction").read_text(encoding="utf-8").splitlines()
    start = time.perf_counter()
    p = Preprocessor(protected=build_protected_vocab(texts))
    results = [p.process(t) for t in texts]
    assert time.perf_counter() - start < 30
    assert all(r.tokens for r in results)
    assert sum(r.truncated for r in results) >= 1
