"""Plan metrics of Sec. 6.1, as pure functions over behavior lists, and a corpus summary.

- Exact Match (EM): 1 when the predicted behaviors equal the gold behaviors, else 0.
- F1: per example, precision and recall of the overlap of the two behavior
  *multisets* (each behavior counted as often as it occurs in both), and their
  harmonic mean; 0 when nothing overlaps, 1 when both plans are empty. The corpus
  F1 is the mean over examples.
- Edit Distance (ED): Levenshtein distance (insertions, deletions, substitutions).
- Goal Match (GM): 1 only when the predicted plan executes on the map and the gold
  goal is the *only* node it can end at. On place-level maps a behavior-only plan
  can end at several nodes (the last of ``BehavioralGraph.reachable_sets``); such an
  ambiguous prediction gets 0, even when the gold goal is among its ends. A plan that
  cannot execute has no end node and gets 0. An edge-pointing decoder has exactly
  one end node, so its GM is plain "reached the gold goal".

>>> exact_match(["oor", "lt"], ["oor", "lt"]), f1(["oor", "cf"], ["oor", "lt"])
(1.0, 0.5)
>>> edit_distance(["oor", "cf", "lt"], ["oor", "lt"]), goal_match({"R-1"}, "R-1")
(1, 1.0)
>>> goal_match({"R-1", "O-2"}, "R-1")
0.0
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Collection, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from app.errors import InputError
from app.graph.behavioral import BehavioralGraph

__all__ = [
    "CorpusItem",
    "CorpusScores",
    "MetricsError",
    "alignment",
    "cf_run_pairs",
    "cf_run_summary",
    "edit_distance",
    "exact_match",
    "f1",
    "goal_match",
    "only_cf_counts_differ",
    "predicted_goals",
    "score_corpus",
]


class MetricsError(InputError):
    """A corpus cannot be scored (for example, it is empty)."""


def exact_match(pred: Sequence[str], gold: Sequence[str]) -> float:
    """1.0 when the two behavior sequences are identical, else 0.0."""
    return 1.0 if list(pred) == list(gold) else 0.0


def only_cf_counts_differ(pred: Sequence[str], gold: Sequence[str]) -> bool:
    """A wrong plan that is right once every run of ``cf`` counts as one.

    This error analysis separates the count of corridor steps, which these
    place-level maps do not show, from the rest of the plan.

    >>> only_cf_counts_differ(["oor", "cf", "iol"], ["oor", "cf", "cf", "iol"])
    True
    >>> only_cf_counts_differ(["oor", "iol"], ["oor", "cf", "iol"])  # a run missing entirely
    False
    >>> only_cf_counts_differ(["oor", "cf"], ["oor", "cf"])  # right plans are not counted
    False
    """
    return list(pred) != list(gold) and cf_run_pairs(pred, gold) is not None


def _collapsed(plan: Sequence[str]) -> list[tuple[str, int]]:
    """The plan with each run of ``cf`` as one ``("cf", length)``; other steps count 1."""
    out: list[tuple[str, int]] = []
    for b in plan:
        if b == "cf" and out and out[-1][0] == "cf":
            out[-1] = ("cf", out[-1][1] + 1)
        else:
            out.append((b, 1))
    return out


def cf_run_pairs(pred: Sequence[str], gold: Sequence[str]) -> list[tuple[int, int]] | None:
    """``(gold length, predicted length)`` of each ``cf`` run, when the two plans agree
    once every run counts as one; ``None`` when they differ in anything else.

    >>> cf_run_pairs(["oor", "cf", "iol"], ["oor", "cf", "cf", "iol"])
    [(2, 1)]
    >>> cf_run_pairs(["ool", "cf", "lt", "cf", "ior"], ["ool", "cf", "lt", "cf", "ior"])
    [(1, 1), (1, 1)]
    >>> cf_run_pairs(["oor", "iol"], ["oor", "cf", "iol"]) is None  # a run missing entirely
    True
    """
    p, g = _collapsed(pred), _collapsed(gold)
    if [b for b, _ in p] != [b for b, _ in g]:
        return None
    return [(gk, pk) for (b, pk), (_, gk) in zip(p, g, strict=True) if b == "cf"]


def f1(pred: Sequence[str], gold: Sequence[str]) -> float:
    """Harmonic mean of precision and recall of the behavior-multiset overlap.

    >>> f1([], []), f1([], ["cf"]), f1(["cf"], []), f1(["cf", "cf"], ["cf"])
    (1.0, 0.0, 0.0, 0.6666666666666666)
    """
    if not pred and not gold:
        return 1.0
    overlap = sum((Counter(pred) & Counter(gold)).values())
    if overlap == 0:
        return 0.0
    precision = overlap / len(pred)
    recall = overlap / len(gold)
    return 2 * precision * recall / (precision + recall)


def _table(pred: Sequence[str], gold: Sequence[str]) -> list[list[int]]:
    d = [[0] * (len(gold) + 1) for _ in range(len(pred) + 1)]  # d[i][j]: pred[:i] -> gold[:j]
    for i in range(len(pred) + 1):
        d[i][0] = i
    for j in range(len(gold) + 1):
        d[0][j] = j
    for i in range(1, len(pred) + 1):
        for j in range(1, len(gold) + 1):
            cost = 0 if pred[i - 1] == gold[j - 1] else 1
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost)
    return d


def edit_distance(pred: Sequence[str], gold: Sequence[str]) -> int:
    """Fewest insertions, deletions and substitutions that turn ``pred`` into ``gold``.

    >>> edit_distance([], ["oor", "lt"]), edit_distance(["lt"], ["rt"])
    (2, 1)
    """
    return _table(pred, gold)[len(pred)][len(gold)]


def alignment(pred: Sequence[str], gold: Sequence[str]) -> list[tuple[str | None, str | None]]:
    """One minimal edit-distance alignment as ``(gold, pred)`` pairs, in plan order.

    ``(g, None)`` is a gold behavior the prediction missed, ``(None, p)`` an extra
    predicted one, and ``(g, p)`` with ``g != p`` a substitution. Tracing back from
    the plans' ends, ties prefer a match or substitution, then a missed gold
    behavior, so the result is deterministic.

    >>> alignment(["oor", "rt", "cf"], ["oor", "lt", "cf"])
    [('oor', 'oor'), ('lt', 'rt'), ('cf', 'cf')]
    >>> alignment(["oor", "cf"], ["oor"])
    [('oor', 'oor'), (None, 'cf')]
    """
    d = _table(pred, gold)
    i, j = len(pred), len(gold)
    out: list[tuple[str | None, str | None]] = []
    while i > 0 or j > 0:
        if i > 0 and j > 0 and d[i][j] == d[i - 1][j - 1] + (pred[i - 1] != gold[j - 1]):
            out.append((gold[j - 1], pred[i - 1]))
            i, j = i - 1, j - 1
        elif j > 0 and d[i][j] == d[i][j - 1] + 1:
            out.append((gold[j - 1], None))
            j -= 1
        else:
            out.append((None, pred[i - 1]))
            i -= 1
    out.reverse()
    return out


def goal_match(pred_goals: Collection[str], gold_goal: str) -> float:
    """1.0 when ``pred_goals`` is exactly ``{gold_goal}``; ambiguous or empty sets give 0.0.

    ``pred_goals`` is every node the predicted plan can end at: empty when the plan
    cannot execute, one node for an edge-pointing decoder, possibly several for a
    behavior-only plan on a place-level map.

    >>> goal_match(set(), "R-1"), goal_match(["R-1"], "R-1"), goal_match(["O-2"], "R-1")
    (0.0, 1.0, 0.0)
    """
    goals = set(pred_goals)
    return 1.0 if goals == {gold_goal} else 0.0


def predicted_goals(graph: BehavioralGraph, start: str, behaviors: Sequence[str]
                    ) -> frozenset[str]:
    """The nodes a behavior-only plan can end at (empty when it cannot execute)."""
    return graph.reachable_sets(start, behaviors)[-1]


def cf_run_summary(pairs: Iterable[tuple[int, int]]) -> dict[str, Any]:
    """How often predicted ``cf`` runs have the gold length: shares (%) exact, too short
    and too long, and the exact share by gold length.

    >>> cf_run_summary([(2, 1), (1, 1), (1, 1), (3, 4)])["exact"]
    50.0
    >>> cf_run_summary([])
    {'runs': 0, 'exact': 0.0, 'short': 0.0, 'long': 0.0, 'by_gold': []}
    """
    rows = list(pairs)
    n = len(rows)
    by: Counter[int] = Counter(g for g, _ in rows)
    ok: Counter[int] = Counter(g for g, p in rows if g == p)
    return {"runs": n,
            "exact": 100 * sum(g == p for g, p in rows) / n if n else 0.0,
            "short": 100 * sum(p < g for g, p in rows) / n if n else 0.0,
            "long": 100 * sum(p > g for g, p in rows) / n if n else 0.0,
            "by_gold": [{"length": k, "n": by[k], "exact": 100 * ok[k] / by[k]}
                        for k in sorted(by)]}


@dataclass(frozen=True)
class CorpusItem:
    """One scored example: predicted and gold behaviors, predicted end nodes, gold goal.

    ``valid`` says whether the prediction executes on the map; left as ``None`` it is
    taken to be "has at least one end node".
    """

    pred: tuple[str, ...]
    gold: tuple[str, ...]
    pred_goals: frozenset[str]
    gold_goal: str
    valid: bool | None = None

    @property
    def is_valid(self) -> bool:
        return bool(self.pred_goals) if self.valid is None else self.valid

    @classmethod
    def from_behaviors(cls, graph: BehavioralGraph, start: str, pred: Sequence[str],
                       gold: Sequence[str], gold_goal: str) -> CorpusItem:
        """Score a behavior-only prediction: its end nodes come from the map."""
        goals = predicted_goals(graph, start, pred)
        return cls(tuple(pred), tuple(gold), goals, gold_goal, bool(goals))


@dataclass
class CorpusScores:
    """Corpus means. EM, F1, GM and ``invalid`` are percentages; ED is a mean count."""

    n: int
    em: float
    f1: float  # mean of the per-example F1
    ed: float  # mean edit distance
    gm: float
    invalid: float  # share of predictions that cannot execute on their map
    cf_counts_only: float = 0.0  # share wrong only in how many cf steps a run takes
    by_length: list[dict[str, Any]] = field(default_factory=list)  # gold length -> n, em
    by_position: list[dict[str, Any]] = field(default_factory=list)  # plan index -> n, accuracy
    confusions: list[dict[str, Any]] = field(default_factory=list)  # gold -> pred substitutions
    # cf runs of the plans right but for their counts (exact ones too): cf_run_summary
    cf_runs: dict[str, Any] = field(default_factory=dict)
    missed: dict[str, int] = field(default_factory=dict)  # gold behaviors the prediction lacks
    extra: dict[str, int] = field(default_factory=dict)  # predicted behaviors not in gold

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def headline(self) -> dict[str, float]:
        return {"EM": self.em, "F1": self.f1, "ED": self.ed, "GM": self.gm}


def _tally_alignment(it: CorpusItem, subs: Counter[tuple[str, str]], missed: Counter[str],
                     extra: Counter[str]) -> None:
    """Count the substitutions, missed and extra behaviors of one example's alignment."""
    for g_b, p_b in alignment(it.pred, it.gold):
        if g_b is None and p_b is not None:
            extra[p_b] += 1
        elif p_b is None and g_b is not None:
            missed[g_b] += 1
        elif g_b != p_b and g_b is not None and p_b is not None:
            subs[(g_b, p_b)] += 1


def score_corpus(items: Iterable[CorpusItem], *, top_confusions: int = 10) -> CorpusScores:
    """EM, F1, ED, GM and the error analysis over a corpus of scored examples.

    ``by_position[i]`` counts the examples whose gold plan has a step ``i`` and how
    often ``pred[i] == gold[i]`` there (a prediction too short is wrong). Confusions
    are the substitutions of each example's edit-distance alignment.

    >>> s = score_corpus([CorpusItem(("oor", "lt"), ("oor", "lt"), frozenset({"C-2"}), "C-2"),
    ...                   CorpusItem(("oor",), ("oor", "lt"), frozenset({"C-1"}), "C-2")])
    >>> s.em, s.f1, s.ed, s.gm, s.invalid
    (50.0, 83.33333333333333, 0.5, 50.0, 0.0)
    """
    rows = list(items)
    if not rows:
        raise MetricsError("cannot score an empty corpus")
    em = f1_sum = ed = gm = invalid = cf_only = 0.0
    length_n: Counter[int] = Counter()
    length_em: Counter[int] = Counter()
    pos_n: Counter[int] = Counter()
    pos_ok: Counter[int] = Counter()
    subs: Counter[tuple[str, str]] = Counter()
    missed: Counter[str] = Counter()
    extra: Counter[str] = Counter()
    run_pairs: list[tuple[int, int]] = []
    for it in rows:
        hit = exact_match(it.pred, it.gold)
        em += hit
        f1_sum += f1(it.pred, it.gold)
        ed += edit_distance(it.pred, it.gold)
        gm += goal_match(it.pred_goals, it.gold_goal) if it.is_valid else 0.0
        invalid += not it.is_valid
        pairs = cf_run_pairs(it.pred, it.gold)
        cf_only += pairs is not None and it.pred != it.gold
        run_pairs += pairs or []
        length_n[len(it.gold)] += 1
        length_em[len(it.gold)] += int(hit)
        for i, g in enumerate(it.gold):
            pos_n[i] += 1
            pos_ok[i] += int(i < len(it.pred) and it.pred[i] == g)
        _tally_alignment(it, subs, missed, extra)
    n = len(rows)
    return CorpusScores(
        n=n, em=100 * em / n, f1=100 * f1_sum / n, ed=ed / n, gm=100 * gm / n,
        invalid=100 * invalid / n, cf_counts_only=100 * cf_only / n,
        by_length=[{"length": k, "n": length_n[k], "em": 100 * length_em[k] / length_n[k]}
                   for k in sorted(length_n)],
        by_position=[{"position": i, "n": pos_n[i], "accuracy": 100 * pos_ok[i] / pos_n[i]}
                     for i in sorted(pos_n)],
        confusions=[{"gold": g, "pred": p, "count": c}
                    for (g, p), c in sorted(subs.items(), key=lambda kv: (-kv[1], kv[0]))
                    [:top_confusions]],
        cf_runs=cf_run_summary(run_pairs),
        missed=dict(sorted(missed.items(), key=lambda kv: (-kv[1], kv[0]))),
        extra=dict(sorted(extra.items(), key=lambda kv: (-kv[1], kv[0]))),
    )
