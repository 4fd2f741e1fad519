"""Instruction preprocessing as in Sec. 6.3: lowercase, tokenize, split, spell-check, lemmatize.

Everything runs offline: spelling uses the English frequency list shipped inside
``pyspellchecker``, lemmas come from the lookup tables shipped inside ``lemminflect``.
Domain words (behaviors, place and landmark types, ordinals, numbers) and every
token frequent in the training text are *protected*: they are never "corrected".

>>> p = Preprocessor(PreprocessConfig(spellcheck=False))
>>> p.tokens("Leave Office12, turn LEFT and pass 2 lamps.")
['leave', 'office', '12', ',', 'turn', 'left', 'and', 'pass', '2', 'lamp', '.']
>>> p.tokens("Enter room-3, the 2nd door")
['enter', 'room', '3', ',', 'the', 'second', 'door']
"""

from __future__ import annotations

import re
import unicodedata
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from app.errors import InputError
from app.maps.schema import LANDMARK_TYPES, NODE_TYPES
from app.text.spelling import SpellingCorrector, lemmatize

__all__ = [
    "DOMAIN_WORDS",
    "PreprocessConfig",
    "PreprocessError",
    "PreprocessResult",
    "Preprocessor",
    "build_protected_vocab",
    "tokenize",
]

ORDINALS = (
    "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth",
    "tenth", "eleventh", "twelfth", "thirteenth", "fourteenth", "fifteenth", "sixteenth",
    "seventeenth", "eighteenth", "nineteenth", "twentieth",
)
NUMBER_WORDS = (
    "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    "eleven", "twelve", "once", "twice", "both", "last", "next", "another",
)
NAVIGATION_WORDS = (
    "left", "right", "straight", "forward", "ahead", "back", "behind", "across", "through",
    "past", "pass", "between", "turn", "exit", "enter", "leave", "go", "out", "into", "onto",
    "door", "doorway", "hallway", "corridor", "hall", "end", "corner", "side", "intersection",
    "office", "room", "kitchen", "bathroom", "lab", "laboratory", "restroom", "toilet",
    "continue", "follow", "take", "walk", "head", "stop", "until", "toward", "towards",
)
LANDMARK_WORDS = (*LANDMARK_TYPES, "fridge", "dustbin", "bookshelf", "tv", "photo")
DOMAIN_WORDS: frozenset[str] = frozenset(
    (*ORDINALS, *NUMBER_WORDS, *NAVIGATION_WORDS, *LANDMARK_WORDS, *NODE_TYPES)
)
"""Words that are never corrected nor lemmatized away from their surface form."""

_ORDINAL_DIGITS = {f"{i}{s}": ORDINALS[i - 1] for i, s in (
    (1, "st"), (2, "nd"), (3, "rd"), *((k, "th") for k in range(4, 21))
)}
_ALNUM_RUN = re.compile(r"\d+(?:st|nd|rd|th)(?![a-z])|\d+|[a-z]+(?:'[a-z]+)?")
SENTENCE_PUNCT = frozenset({".", ","})
_PUNCT_MAP = {".": ".", "!": ".", "?": ".", ",": ",", ";": ",", ":": ",", "&": "and"}


class PreprocessError(InputError):
    """An instruction or a saved preprocessor cannot be used."""


@dataclass(frozen=True)
class PreprocessConfig:
    lowercase: bool = True  # instructions have odd capitalisation; case carries no plan information
    split_alnum: bool = True  # "office12" -> "office 12": names and numbers become separate tokens
    spellcheck: bool = True  # rare misspelt tokens map onto known words instead of <unk>
    lemmatize: bool = True  # "doors" -> "door": fewer, more frequent word types
    max_words: int = 150  # the paper's limit (Sec. 6.3); counts words, not "." and ","
    ordinals_as_words: bool = True  # "2nd" -> "second", one token type per ordinal
    punctuation: bool = True  # keep "." and "," tokens: they separate the steps of a route

    def __post_init__(self) -> None:
        if not isinstance(self.max_words, int) or self.max_words < 1:
            raise PreprocessError(f"max_words must be a positive integer, got {self.max_words!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PreprocessConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise PreprocessError(f"unknown preprocessing setting(s): {', '.join(unknown)}")
        return cls(**dict(data))


@dataclass(frozen=True)
class PreprocessResult:
    tokens: list[str]
    truncated: bool  # True when the instruction had more than ``max_words`` words
    original_length: int  # token count (punctuation included) before truncation


def tokenize(text: str, *, lowercase: bool = True, split_alnum: bool = True,
             punctuation: bool = True) -> list[str]:
    """Words, numbers and sentence punctuation; hyphens, quotes and brackets separate words.
    Letters with accents and full-width forms read as their plain letters.

    >>> tokenize("Go to Room-0; it's the 3rd door (left)")
    ['go', 'to', 'room', '0', ',', "it's", 'the', '3rd', 'door', 'left']
    >>> tokenize("office12 o12", split_alnum=False)
    ['office12', 'o12']
    >>> tokenize("Ｅｘｉｔ the café")
    ['exit', 'the', 'cafe']
    """
    if not isinstance(text, str):
        raise PreprocessError(f"instruction must be a string, got {type(text).__name__}")
    if not text.isascii():  # compatibility forms to their letters, accents left off
        text = "".join(c for c in unicodedata.normalize("NFKD", text)
                       if not unicodedata.combining(c))
    text = text.replace("\u2019", "'").replace("\u2018", "'")
    if lowercase:
        text = text.lower()
    out: list[str] = []
    for raw in re.findall(r"[A-Za-z0-9']+|[.,;:!?&]", text):
        if raw in _PUNCT_MAP:
            if punctuation or raw == "&":
                out.append(_PUNCT_MAP[raw])
            continue
        word = raw.strip("'")
        if not word:
            continue
        if split_alnum:
            out.extend(_ALNUM_RUN.findall(word) if _has_alnum_mix(word) else [word])
        else:
            out.append(word)
    return out


def _has_alnum_mix(word: str) -> bool:
    return any(c.isdigit() for c in word) and any(c.isalpha() for c in word)


def build_protected_vocab(texts: Iterable[str], *, min_count: int = 3,
                          config: PreprocessConfig | None = None) -> dict[str, int]:
    """Tokens seen at least ``min_count`` times in ``texts``, with their counts.

    Tokenized as ``config`` says, before any correction. The counts rank spelling
    candidates; a caller may also treat the result as a plain set of tokens.

    >>> build_protected_vocab(["turn lft", "lft then rigth", "lft"], min_count=2)
    {'lft': 3}
    """
    cfg = config or PreprocessConfig()
    counts: Counter[str] = Counter()
    for text in texts:
        counts.update(tokenize(text, lowercase=cfg.lowercase, split_alnum=cfg.split_alnum,
                               punctuation=False))
    return {t: c for t, c in sorted(counts.items()) if c >= min_count}


class Preprocessor:
    """Turns an instruction into model tokens; deterministic, with cached corrections.

    ``protected`` holds the frequent training tokens; with the corrections and
    lemmas found so far it is saved alongside a model (``to_dict``), so that a
    loaded model preprocesses exactly as it did in training. The saved lemmas are
    only a memo of :func:`lemmatize`: with them, an instruction in known words
    never loads lemminflect's tables (over a second on a small CPU).
    """

    def __init__(self, config: PreprocessConfig | None = None,
                 protected: Mapping[str, int] | Iterable[str] = (),
                 corrections: Mapping[str, str] | None = None,
                 lemmas: Mapping[str, str] | None = None):
        self.config = config or PreprocessConfig()
        counts = (dict(protected) if isinstance(protected, Mapping)
                  else dict.fromkeys(protected, 0))
        for token, count in counts.items():
            if not isinstance(token, str) or not isinstance(count, int) or count < 0:
                raise PreprocessError(f"protected vocabulary: bad entry {token!r}: {count!r}")
        self._train_counts = dict(sorted(counts.items()))
        self.counts: dict[str, int] = {w: 0 for w in DOMAIN_WORDS} | self._train_counts
        self.protected: frozenset[str] = frozenset(self.counts)
        self._corrector: SpellingCorrector | None = None
        self._corrections: dict[str, str] = dict(corrections or {})
        self._lemmas: dict[str, str] = dict(lemmas or {})

    @property
    def corrector(self) -> SpellingCorrector:
        if self._corrector is None:
            self._corrector = SpellingCorrector(self.counts)
        return self._corrector

    @property
    def corrections(self) -> dict[str, str]:
        """Every token changed by spelling correction so far (a copy)."""
        return {k: v for k, v in sorted(self._corrections.items()) if k != v}

    def correct(self, token: str) -> str:
        """The spelling correction of one lowercase token (cached); may be two words."""
        if token in self.protected or not token.isalpha():
            return token
        hit = self._corrections.get(token)
        if hit is None:
            hit = self.corrector.correct(token)
            self._corrections[token] = hit
        return hit

    def _lemma(self, token: str) -> str:
        if token in DOMAIN_WORDS or not token.isalpha():
            return token
        hit = self._lemmas.get(token)
        if hit is None:
            hit = lemmatize(token)
            self._lemmas[token] = hit
        return hit

    def process(self, text: str) -> PreprocessResult:
        cfg = self.config
        tokens = tokenize(text, lowercase=cfg.lowercase, split_alnum=cfg.split_alnum,
                          punctuation=cfg.punctuation)
        out: list[str] = []
        for token in tokens:
            if cfg.ordinals_as_words and token in _ORDINAL_DIGITS:
                token = _ORDINAL_DIGITS[token]
            words = self.correct(token).split() if cfg.spellcheck else [token]
            if cfg.lemmatize:
                words = [self._lemma(w) for w in words]
            out.extend(words)
        n = len(out)
        n_words = 0
        for i, token in enumerate(out):
            n_words += token not in SENTENCE_PUNCT
            if n_words > cfg.max_words:
                return PreprocessResult(tokens=out[:i], truncated=True, original_length=n)
        return PreprocessResult(tokens=out, truncated=False, original_length=n)

    def tokens(self, text: str) -> list[str]:
        return self.process(text).tokens

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: the config, the protected training tokens, the cached corrections
        and lemmas."""
        return {
            "config": self.config.to_dict(),
            "protected": dict(self._train_counts),
            "corrections": dict(sorted(self._corrections.items())),
            "lemmas": dict(sorted(self._lemmas.items())),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Preprocessor:
        try:
            config = PreprocessConfig.from_dict(data["config"])
            protected = data.get("protected", [])
            corrections = data.get("corrections", {})
            lemmas = data.get("lemmas", {})
        except (KeyError, TypeError) as err:
            raise PreprocessError(f"saved preprocessor lacks {err}") from err
        if not isinstance(protected, list | dict):
            raise PreprocessError("saved preprocessor: 'protected' must map tokens to counts")
        for name, table in (("corrections", corrections), ("lemmas", lemmas)):
            if not isinstance(table, dict) or not all(
                    isinstance(k, str) and isinstance(v, str) for k, v in table.items()):
                raise PreprocessError(f"saved preprocessor: {name!r} must map strings to "
                                      "strings")
        return cls(config, protected, corrections, lemmas)
