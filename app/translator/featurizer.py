"""The featurizer: preprocessing, the word and graph-token vocabularies, cached triplets.

It turns examples, or (map, start, instruction) requests, into :class:`Item`
objects and batches (:func:`app.translator.batch.collate`). Triplet encodings
are cached per (map, start, ordered); graphs per map. It is saved with a model
(:meth:`Featurizer.to_dict`) so that a loaded model reads input exactly as it
did in training.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from app.data.dataset import Example
from app.graph.behavioral import BehavioralGraph
from app.graph.triplets import Triplet, TripletEncoding, encode_triplets
from app.maps.fingerprints import map_fingerprint
from app.maps.schema import BEHAVIORS, NavMap
from app.text.preprocess import PreprocessConfig, Preprocessor, build_protected_vocab
from app.text.vocab import Vocab
from app.translator.errors import EmptyInstruction, TranslatorError, UnknownStart
from app.translator.item import Item

if TYPE_CHECKING:
    from app.translator.batch import Batch

__all__ = ["Featurizer", "map_fingerprint"]

CACHE_SIZE = 4096


class _LRU:
    """A small thread-safe least-recently-used cache of at most ``size`` entries and, when
    ``weigh`` (value → bytes) is given, at most ``max_bytes`` (the newest entry stays).

    >>> cache = _LRU(8, max_bytes=10, weigh=len)
    >>> cache.put("a", "xxxx"); cache.put("b", "yyyy"); cache.put("c", "zzzz")
    >>> cache.get("a"), cache.get("c"), cache.nbytes
    (None, 'zzzz', 8)
    """

    def __init__(self, size: int, *, max_bytes: int | None = None,
                 weigh: Callable[[Any], int] | None = None):
        self.size = size
        self.max_bytes = max_bytes if weigh is not None else None
        self._weigh = weigh
        self._data: OrderedDict[Any, Any] = OrderedDict()
        self._bytes: dict[Any, int] = {}
        self.nbytes = 0
        self._lock = threading.Lock()

    def get(self, key: Any) -> Any:
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                return self._data[key]
        return None

    def put(self, key: Any, value: Any) -> None:
        size = self._weigh(value) if self._weigh is not None else 0
        with self._lock:
            self.nbytes += size - self._bytes.get(key, 0)
            self._data[key], self._bytes[key] = value, size
            self._data.move_to_end(key)
            while len(self._data) > self.size or (
                    self.max_bytes is not None and self.nbytes > self.max_bytes
                    and len(self._data) > 1):
                old, _ = self._data.popitem(last=False)
                self.nbytes -= self._bytes.pop(old)


GRAPH_CACHE = 128  # (map, start) graph encodings an engine keeps, within GRAPH_CACHE_BYTES
GRAPH_CACHE_BYTES = 64 << 20


def graph_cache(weigh: Callable[[Any], int]) -> _LRU:
    """The cache of graph encodings both engines keep: ``weigh`` gives an entry's bytes."""
    return _LRU(GRAPH_CACHE, max_bytes=GRAPH_CACHE_BYTES, weigh=weigh)


class Featurizer:
    def __init__(self, preprocessor: Preprocessor, words: Vocab, graph_tokens: Vocab, *,
                 ordered: bool = False, max_triplets: int = 300):
        self.preprocessor = preprocessor
        self.words = words
        self.graph_tokens = graph_tokens
        self.ordered = ordered
        self.max_triplets = max_triplets
        self._encodings = _LRU(CACHE_SIZE)
        self._triplet_ids = _LRU(CACHE_SIZE)  # id(encoding) -> (encoding, graph-token ids)
        self._graphs = _LRU(256)

    @classmethod
    def build(cls, examples: Sequence[Example], maps: Mapping[str, NavMap], *,
              ordered: bool = False, max_triplets: int = 300, max_words: int = 150,
              min_word_count: int = 1, preprocess: PreprocessConfig | None = None
              ) -> Featurizer:
        """Vocabularies from the training examples and every map they use."""
        config = preprocess or PreprocessConfig(max_words=max_words)
        texts = [ex.instruction for ex in examples]
        protected = build_protected_vocab(texts, config=config)
        pre = Preprocessor(config, protected)
        words = Vocab.build((pre.tokens(t) for t in texts), min_freq=min_word_count)
        graph_tokens = Vocab.build(_graph_token_lists(maps.values()), specials=BEHAVIORS)
        return cls(pre, words, graph_tokens, ordered=ordered, max_triplets=max_triplets)

    def graph(self, navmap: NavMap) -> BehavioralGraph:
        key = map_fingerprint(navmap)
        hit = self._graphs.get(key)
        if hit is None:
            hit = BehavioralGraph(navmap)
            self._graphs.put(key, hit)
        return hit

    def encoding(self, graph: BehavioralGraph, start: str) -> TripletEncoding:
        if start not in graph:
            raise UnknownStart(start, graph.id)
        key = (map_fingerprint(graph.map), start, self.ordered, self.max_triplets)
        hit = self._encodings.get(key)
        if hit is None:
            hit = encode_triplets(graph, start, ordered=self.ordered,
                                  max_triplets=self.max_triplets)
            self._encodings.put(key, hit)
        return hit

    def triplet_tokens(self, triplet: Triplet) -> tuple[str, str, str]:
        """The triplet's tokens as the model reads them: a behavior with landmark
        attributes it has no id for (``cf[vase-l]``) reads as the behavior alone, not as
        an unknown token."""
        source, behavior, target = triplet.tokens
        if behavior not in self.graph_tokens:
            behavior = triplet.edge.behavior
        return source, behavior, target

    def item(self, graph: BehavioralGraph, start: str, instruction: str,
             example: Example | None = None) -> Item:
        if not isinstance(instruction, str) or not instruction.strip():
            raise EmptyInstruction("the instruction is empty")
        enc = self.encoding(graph, start)
        pre = self.preprocessor.process(instruction)
        if not any(any(c.isalnum() for c in t) for t in pre.tokens):
            raise EmptyInstruction(f"the instruction {instruction[:40]!r} has no words")
        warnings = []
        if pre.truncated:
            warnings.append(f"instruction truncated: {pre.original_length} words, only the "
                            f"first {len(pre.tokens)} are used")
        if enc.truncated:
            total = len(enc.triplets) + enc.dropped
            warnings.append(f"map {graph.id!r} truncated: {total} triplets, only "
                            f"{len(enc.triplets)} are used (those around {start} kept)")
        hit = self._triplet_ids.get(id(enc))
        if hit is None or hit[0] is not enc:  # kept beside the encoding it belongs to
            ids = [self.graph_tokens.encode(self.triplet_tokens(t)) for t in enc.triplets]
            hit = (enc, np.array(ids, dtype=np.int64).reshape(len(ids), 3),
                   graph.edge_index(enc.edges))
            self._triplet_ids.put(id(enc), hit)
        return Item(self.words.encode(pre.tokens), enc, hit[1], hit[2], graph, start,
                    self.graph_tokens.id(start), pre.tokens, tuple(warnings), example)

    def items(self, examples: Iterable[Example], maps: Mapping[str, NavMap]) -> list[Item]:
        """Featurize examples once (training reuses the items every epoch)."""
        out = []
        for ex in examples:
            if ex.map_id not in maps:
                raise TranslatorError(f"example {ex.split}:{ex.line + 1} uses map "
                                      f"{ex.map_id!r}, which was not loaded")
            out.append(self.item(self.graph(maps[ex.map_id]), ex.start, ex.instruction, ex))
        return out

    def batch(self, requests: Sequence[tuple[NavMap, str, str]]) -> Batch:
        """An inference batch from (map, start, instruction) requests."""
        from app.translator.batch import collate  # torch; items alone stay torch-free

        return collate([self.item(self.graph(m), s, text) for m, s, text in requests])

    @staticmethod
    def truncation_report(items: Sequence[Item]) -> dict[str, int]:
        return {
            "items": len(items),
            "instructions_truncated": sum(any(w.startswith("instruction") for w in it.warnings)
                                          for it in items),
            "maps_truncated": sum(it.encoding.truncated for it in items),
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "preprocess": self.preprocessor.to_dict(),
            "words": self.words.to_dict(),
            "graph_tokens": self.graph_tokens.to_dict(),
            "ordered": self.ordered,
            "max_triplets": self.max_triplets,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Featurizer:
        try:
            return cls(Preprocessor.from_dict(data["preprocess"]), Vocab.from_dict(data["words"]),
                       Vocab.from_dict(data["graph_tokens"]), ordered=bool(data["ordered"]),
                       max_triplets=int(data["max_triplets"]))
        except KeyError as err:
            raise TranslatorError(f"saved featurizer lacks {err}") from err


def _graph_token_lists(maps: Iterable[NavMap]) -> Iterable[list[str]]:
    for m in maps:
        for e in m.edges:
            yield [e.source, e.attr_token(), e.target]
