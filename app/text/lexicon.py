"""The English tables behind spelling and lemmas, loaded once and cached on disk.

Spelling reads the word-frequency list that ships inside ``pyspellchecker`` and
lemmas the lookup tables that ship inside ``lemminflect``. Reading them from the
packages takes about 0.65 s on a small CPU, which a ``navplan plan`` with one
unseen word would pay every time. So the first read also writes them, unchanged,
to one ``marshal`` file (about 0.1 s to load) in the cache folder:
``$NAVPLAN_CACHE_DIR``, else ``$XDG_CACHE_HOME/navplan``, else ``~/.cache/navplan``.
The file is named by both packages' versions, written aside and renamed into
place, and ignored (then rewritten) when it cannot be read; where the folder is
not writable the tables are simply read from the packages.

>>> lex = lexicon()
>>> lex.frequency("corridor") > 0, lex.frequency("qzxv"), "e" in lex.letters
(True, 0, True)
>>> lex.lemmas("doors")["NOUN"]
('door',)
"""

from __future__ import annotations

import marshal
import os
import threading
from dataclasses import dataclass
from functools import lru_cache
from importlib.metadata import version
from pathlib import Path
from typing import Any

__all__ = ["Lexicon", "cache_dir", "lexicon"]

FORMAT = 1  # bump when the cached layout changes


@dataclass(frozen=True)
class Lexicon:
    """English word frequencies, the letters they use, and lemmas by part of speech."""

    words: dict[str, int]
    letters: frozenset[str]
    longest: int
    lemma_table: dict[str, dict[str, tuple[str, ...]]]
    overrides: dict[str, dict[str, tuple[str, ...]]]

    def frequency(self, word: str) -> int:
        return self.words.get(word, 0)

    def lemmas(self, word: str) -> dict[str, tuple[str, ...]]:
        """``lemminflect.getAllLemmas`` for a lowercase word: its lemmas by UPOS, in
        lowercase as that function gives them for a lowercase word."""
        out = dict(self.lemma_table.get(word, {}))
        out.update(self.overrides.get(word, {}))
        return {pos: tuple(v.lower() for v in lemmas) for pos, lemmas in out.items()}

    def edits1(self, word: str) -> set[str]:
        """Every string one edit from ``word`` over the list's letters (as
        ``SpellChecker.edit_distance_1``)."""
        if len(word) > self.longest + 3:
            return {word}
        splits = [(word[:i], word[i:]) for i in range(len(word) + 1)]
        letters = self.letters
        return ({a + b[1:] for a, b in splits if b}
                | {a + b[1] + b[0] + b[2:] for a, b in splits if len(b) > 1}
                | {a + c + b[1:] for a, b in splits if b for c in letters}
                | {a + c + b for a, b in splits for c in letters})


def cache_dir() -> Path | None:
    """Where the cache file goes; None when there is no home folder to put it in."""
    if env := os.environ.get("NAVPLAN_CACHE_DIR"):
        return Path(env)
    if base := os.environ.get("XDG_CACHE_HOME"):
        return Path(base) / "navplan"
    try:
        return Path.home() / ".cache" / "navplan"
    except (RuntimeError, KeyError):  # no HOME and no password entry
        return None


_lock = threading.Lock()


@lru_cache(maxsize=1)
def lexicon() -> Lexicon:
    """The tables: from the cache file when it is readable, else from the packages."""
    with _lock:
        folder = cache_dir()
        if folder is None:
            return _from_doc(_from_packages())
        path = folder / (f"lexicon-v{FORMAT}-pyspellchecker-{version('pyspellchecker')}"
                         f"-lemminflect-{version('lemminflect')}.marshal")
        try:
            return _from_doc(marshal.loads(path.read_bytes()))
        except (OSError, ValueError, EOFError, TypeError, KeyError):
            pass
        doc = _from_packages()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}-{threading.get_ident()}")
            tmp.write_bytes(marshal.dumps(doc))
            tmp.replace(path)
        except OSError:
            pass  # a read-only home: read from the packages again next time
        return _from_doc(doc)


def _from_doc(doc: dict[str, Any]) -> Lexicon:
    return Lexicon(doc["words"], frozenset(doc["letters"]), doc["longest"], doc["lemmas"],
                   doc["overrides"])


def _from_packages() -> dict[str, Any]:
    from lemminflect import Lemmatizer
    from lemminflect.codecs.LemmaLUCodec import LemmaLUCodec
    from lemminflect.codecs.OverridesCodec import OverridesCodec
    from spellchecker import SpellChecker

    freq = SpellChecker(language="en", distance=1).word_frequency
    lem = Lemmatizer()

    def plain(table: dict[str, dict[str, Any]]) -> dict[str, dict[str, tuple[str, ...]]]:
        return {w: {pos: tuple(v) for pos, v in d.items()} for w, d in table.items()}

    return {"words": {w: int(c) for w, c in freq.dictionary.items()},
            "letters": sorted(freq.letters), "longest": int(freq.longest_word_length),
            "lemmas": plain(LemmaLUCodec.load(lem.lemma_lu_fn)),
            "overrides": plain(OverridesCodec.load(lem.overrides_fn))}
