"""The English tables' disk cache: written once, reused, rebuilt when broken, optional."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from app.text import lexicon as lexicon_module
from app.text.lexicon import lexicon


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    monkeypatch.setenv("NAVPLAN_CACHE_DIR", str(tmp_path / "cache"))
    lexicon.cache_clear()
    yield tmp_path / "cache"
    lexicon.cache_clear()


def test_the_first_read_writes_the_cache_and_the_next_reads_it(
        cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = lexicon()
    files = list(cache.glob("lexicon-*.marshal"))
    assert len(files) == 1 and "pyspellchecker-" in files[0].name
    lexicon.cache_clear()

    def no_packages() -> None:
        raise AssertionError("read the packages although the cache was there")

    monkeypatch.setattr(lexicon_module, "_from_packages", no_packages)
    again = lexicon()
    assert again.words == first.words and again.lemmas("shelves")["NOUN"] == ("shelf",)


def test_a_broken_cache_file_is_read_from_the_packages_and_rewritten(cache: Path) -> None:
    lexicon()
    path = next(cache.glob("lexicon-*.marshal"))
    path.write_bytes(b"not marshal")
    lexicon.cache_clear()
    assert lexicon().frequency("door") > 0
    assert path.stat().st_size > 1_000_000


def test_an_unwritable_cache_folder_still_gives_the_tables(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a file where the folder would be")
    monkeypatch.setenv("NAVPLAN_CACHE_DIR", str(blocker / "cache"))
    lexicon.cache_clear()
    try:
        assert lexicon().frequency("door") > 0
    finally:
        lexicon.cache_clear()


def test_edits_match_the_spell_checker() -> None:
    from spellchecker import SpellChecker

    spell = SpellChecker(language="en", distance=1)
    for word in ("corridr", "lfet", "kitchen", "x" * 40):
        assert lexicon().edits1(word) == spell.edit_distance_1(word)
