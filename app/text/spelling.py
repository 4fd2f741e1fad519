"""Offline spelling correction and lemmatization for single lowercase tokens.

Spelling uses the English word-frequency list that ships inside ``pyspellchecker``;
lemmas come from the lookup tables that ship inside ``lemminflect``. Neither
downloads anything; :mod:`app.text.lexicon` reads both and caches them on disk.

Correction is conservative, and only ever applied to a token that is neither
protected nor in the dictionary, with three or more letters:

1. a protected word one edit away by a swap, a missing letter or a wrong letter
   (``"corridr"`` -> ``"corridor"``);
2. a protected word one edit away by an extra letter (``"leftt"`` -> ``"left"``), or two
   protected words run together (``"turnleft"`` -> ``"turn left"``), each of two or more
   letters or "a", whichever is more frequent in training (the split counts its rarer half);
3. for tokens of four or more letters, a protected word two edits away;
4. for tokens of four or more letters, any dictionary word one edit away;
5. otherwise the token is kept as it is.

Within a step, candidates rank by kind of edit (in the order of step 1), then by
their count in the training text, then by their English frequency, then by the
word itself, so the result is deterministic.

>>> c = SpellingCorrector({"left": 9, "turn": 5, "our": 7, "corridor": 4})
>>> c.correct("lfet"), c.correct("turnleft"), c.correct("corrdior"), c.correct("xq")
('left', 'turn left', 'corridor', 'xq')
>>> c.correct("tur"), c.correct("leftt"), c.correct("corrdr")
('turn', 'left', 'corridor')
>>> lemmatize("doors"), lemmatize("walked"), lemmatize("left"), lemmatize("shelves")
('door', 'walk', 'left', 'shelf')
"""

from __future__ import annotations

from collections.abc import Mapping

from app.text.lexicon import lexicon

__all__ = ["SpellingCorrector", "edit_kind", "lemmatize", "osa_distance"]

MIN_LENGTH = 3  # shorter tokens ("o", "rm") are left alone: too many words lie one edit away
MIN_LENGTH_LOOSE = 4  # two edits (towards protected words) and plain dictionary words: longer only


def osa_distance(a: str, b: str) -> int:
    """Optimal string alignment distance: insertions, deletions, substitutions, transpositions.

    >>> osa_distance("corridor", "corirdor"), osa_distance("hall", "hal"), osa_distance("", "ab")
    (1, 1, 2)
    """
    prev2: list[int] = []
    prev = list(range(len(b) + 1))
    for i in range(1, len(a) + 1):
        cur = [i] + [0] * len(b)
        for j in range(1, len(b) + 1):
            cost = 0 if a[i - 1] == b[j - 1] else 1
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        prev2, prev = prev, cur
    return prev[len(b)]


def edit_kind(token: str, candidate: str) -> int:
    """0 swap, 1 missing letter, 2 wrong letter, 3 extra letter (one-edit pairs only).

    >>> edit_kind("lfet", "left"), edit_kind("lft", "left"), edit_kind("lept", "left")
    (0, 1, 2)
    >>> edit_kind("leftt", "left")
    3
    """
    if len(candidate) > len(token):
        return 1
    if len(candidate) < len(token):
        return 3
    diff = [i for i, (a, b) in enumerate(zip(token, candidate, strict=True)) if a != b]
    swapped = (len(diff) == 2 and diff[1] == diff[0] + 1
               and token[diff[0]] == candidate[diff[1]] and token[diff[1]] == candidate[diff[0]])
    return 0 if swapped else 2


class SpellingCorrector:
    """Corrects rare unknown tokens, preferring the protected (domain and frequent) words.

    ``protected`` maps each protected word to its count in the training text
    (0 for domain words never seen there); a plain set of words also works.
    """

    def __init__(self, protected: Mapping[str, int] | frozenset[str]):
        self.counts: dict[str, int] = (
            dict(protected) if isinstance(protected, Mapping) else dict.fromkeys(protected, 0))
        self._by_length: dict[int, list[str]] = {}
        for word in sorted(self.counts):
            if word.isalpha():
                self._by_length.setdefault(len(word), []).append(word)

    def _freq(self, word: str) -> int:
        return lexicon().frequency(word)

    def _rank(self, word: str) -> tuple[int, int, str]:
        return (-self.counts.get(word, 0), -self._freq(word), word)

    def correct(self, token: str) -> str:
        """The corrected token; two space-separated words when it was a run-together pair."""
        if token in self.counts or len(token) < MIN_LENGTH or not token.isalpha():
            return token
        english = lexicon()
        if token in english.words:
            return token
        edits1 = english.edits1(token)
        near = sorted((edit_kind(token, w), *self._rank(w)) for w in edits1 if w in self.counts)
        if near and near[0][0] < 3:
            return near[0][-1]
        split = self._split(token)
        if near and (split is None or -near[0][1] > split[0]):
            return near[0][-1]  # "ithe" -> "the" rather than "it he": the rarer half loses
        if split is not None:
            return split[1]
        if len(token) < MIN_LENGTH_LOOSE:
            return token
        far = self._protected_within(token, 2)
        if far is not None:
            return far
        known = sorted(self._rank(w) for w in edits1 if w in english.words)
        return known[0][-1] if known else token

    def _split(self, token: str) -> tuple[int, str] | None:
        """The best split into two protected words, with the count of its rarer half."""
        found: list[tuple[int, str]] = []
        for i in range(1, len(token)):
            left, right = token[:i], token[i:]
            if min(len(left), len(right)) < 2 and "a" not in (left, right):
                continue  # a stray letter is a typo, not a word: "leftt" is not "left t"
            if left in self.counts and right in self.counts:
                score = min(self.counts[left], self.counts[right])
                found.append((-score, f"{left} {right}"))
        if not found:
            return None
        score, words = min(found)
        return -score, words

    def _protected_within(self, token: str, limit: int) -> str | None:
        found: list[tuple[int, int, int, str]] = []
        for length in range(len(token) - limit, len(token) + limit + 1):
            for word in self._by_length.get(length, []):
                d = osa_distance(token, word)
                if d <= limit:
                    found.append((d, *self._rank(word)))
        return min(found)[-1] if found else None


def lemmatize(word: str) -> str:
    """The dictionary lemma of a lowercase word; nouns first, like WordNet's default.

    Words ending in -ing/-ed take their verb lemma when they have one, so "turning"
    and "turned" meet "turn"; "left" stays "left" (its noun and adjective reading).
    """
    lemmas = lexicon().lemmas(word)
    order = ("VERB", "NOUN", "ADJ", "ADV") if word.endswith(("ing", "ed")) else (
        "NOUN", "VERB", "ADJ", "ADV")
    for upos in order:
        if lemmas.get(upos):
            return lemmas[upos][0]
    return word
