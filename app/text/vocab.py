"""A token vocabulary: ``<pad>`` = 0, ``<unk>`` = 1, optional extra specials, then the words.

>>> v = Vocab.build([["turn", "left"], ["turn", "right"]], min_freq=1)
>>> len(v), v.encode(["turn", "up"]), v.decode([2, 3])
(5, [2, 1], ['turn', 'left'])
>>> Vocab.from_dict(v.to_dict()) == v
True
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from app.errors import InputError

__all__ = ["PAD", "PAD_ID", "UNK", "UNK_ID", "Vocab", "VocabError"]

PAD, UNK = "<pad>", "<unk>"
PAD_ID, UNK_ID = 0, 1


class VocabError(InputError):
    """A vocabulary cannot be built or read, or an id is out of range."""


class Vocab:
    """Maps tokens to ids and back; unknown tokens encode as ``<unk>``."""

    def __init__(self, tokens: Sequence[str]):
        if tuple(tokens[:2]) != (PAD, UNK):
            raise VocabError(f"a vocabulary must start with {PAD!r}, {UNK!r}; got {tokens[:2]!r}")
        index: dict[str, int] = {}
        for i, token in enumerate(tokens):
            if not isinstance(token, str) or not token:
                raise VocabError(f"token {i} must be a non-empty string, got {token!r}")
            if token in index:
                raise VocabError(f"token {token!r} appears twice (ids {index[token]} and {i})")
            index[token] = i
        self.itos: tuple[str, ...] = tuple(tokens)
        self.stoi: dict[str, int] = index

    @classmethod
    def build(cls, token_lists: Iterable[Sequence[str]], *, min_freq: int = 1,
              specials: Sequence[str] = ()) -> Vocab:
        """Specials, then tokens seen at least ``min_freq`` times, most frequent first.

        Ties are ordered alphabetically, so the same corpus always gives the same ids.
        """
        if min_freq < 1:
            raise VocabError(f"min_freq must be at least 1, got {min_freq}")
        counts: Counter[str] = Counter()
        for tokens in token_lists:
            counts.update(tokens)
        head = [PAD, UNK, *specials]
        taken = set(head)
        words = sorted((t for t, c in counts.items() if c >= min_freq and t not in taken),
                       key=lambda t: (-counts[t], t))
        return cls([*head, *words])

    def __len__(self) -> int:
        return len(self.itos)

    def __contains__(self, token: object) -> bool:
        return token in self.stoi

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Vocab) and self.itos == other.itos

    def __hash__(self) -> int:
        return hash(self.itos)

    def __repr__(self) -> str:
        return f"Vocab({len(self)} tokens)"

    def id(self, token: str) -> int:
        return self.stoi.get(token, UNK_ID)

    def encode(self, tokens: Iterable[str]) -> list[int]:
        return [self.stoi.get(t, UNK_ID) for t in tokens]

    def decode(self, ids: Iterable[int], *, skip_pad: bool = False) -> list[str]:
        out: list[str] = []
        for i in ids:
            if not 0 <= i < len(self.itos):
                raise VocabError(f"id {i} is outside the vocabulary (size {len(self.itos)})")
            if skip_pad and i == PAD_ID:
                continue
            out.append(self.itos[i])
        return out

    def coverage(self, tokens: Iterable[str]) -> float:
        """Share of ``tokens`` that are in the vocabulary (1.0 for no tokens)."""
        seen = known = 0
        for t in tokens:
            seen += 1
            known += t in self.stoi
        return known / seen if seen else 1.0

    def to_dict(self) -> dict[str, Any]:
        return {"tokens": list(self.itos)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Vocab:
        tokens = data.get("tokens") if isinstance(data, Mapping) else None
        if not isinstance(tokens, list):
            raise VocabError("saved vocabulary must be an object with a 'tokens' list")
        return cls(tokens)
