"""The rows of Table 3, each defined once: the paper's seven and navplan's own.

A :class:`Row` holds everything about one row: its title, model and training
settings, where its word vectors start, whose runs it reuses, the members of an
ensemble, and which extra seeds ``make table3-seeds`` gives it. :data:`TABLE3`
lists them in report order, with the rows tried and taken out of the code
(:class:`RetiredRow`) where their records sit in the report. Everything else is
derived from it: :data:`ROWS`, the order of work :data:`ROW_ORDER` and the row
groups the Makefile reads (:data:`GROUPS`, ``navplan table3 --group``).

>>> row("ours-mask-ordered").model.mask, row("ours-mask-ordered").model.ordered_triplets
(True, True)
>>> row("edge-pointer-averaged").runs, row("edge-pointer-averaged").averaged
('edge-pointer-wordpiece', True)
>>> group("seeds-full")[-3:]
('ours-mask-ordered', 'edge-pointer-wordpiece', 'edge-pointer-averaged')
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

from app.translator.config import ConfigError, ModelConfig, TrainConfig

__all__ = ["GROUPS", "KINDS", "MODELS", "RETIRED", "ROWS", "ROW_ORDER", "TABLE3", "RetiredRow",
           "Row", "default_rows", "group", "row"]

KINDS = ("full", "heldout")  # the two runs of a row and seed (app.experiments.table3)


@dataclass(frozen=True)
class Row:
    """One row of the table: what it trains, how, and which runs it shares."""

    name: str  # its name on the command line and its folder under runs/table3
    title: str  # its name in the report and on its model card
    model: ModelConfig
    train: Mapping[str, Any] = field(default_factory=dict, hash=False)  # TrainConfig changes
    embeddings: str | None = None  # None: word vectors learned from scratch; else a
    # app.translator.training.train.load_embeddings spec such as "wordpiece"
    runs_of: str | None = None  # the row whose runs it reuses, its final weights the mean
    # of their best and last epochs (app.translator.training.averaging): no training
    members: str | None = None  # an ensemble of this row's runs: no training of its own
    member_seeds: tuple[int, ...] = ()  # the seeds of the ensemble's members
    paper: bool = False  # a row of the paper's Table 3 (its figures stand beside it)
    seed_kinds: tuple[str, ...] = ()  # the runs make table3-seeds repeats with seeds 1, 2
    priority: int = 0  # order of work, lowest first: a partial table answers the main
    # comparisons first
    fine_only: bool = False  # a row for fine-grained maps: left out of the place-level table
    weights: str = "float16"  # how its model folder stores the weights
    # (app.translator.store.quantize): int8 for a row whose map memory passes 3 MB in float16

    @property
    def runs(self) -> str:
        """The row whose training runs this one reads: itself, or ``runs_of``."""
        return self.runs_of or self.name

    @property
    def averaged(self) -> bool:
        return self.runs_of is not None

    @property
    def ensemble(self) -> tuple[str, tuple[int, ...]] | None:
        """``(member row, seeds)`` of an ensemble row; None for a row that trains."""
        return None if self.members is None else (self.members, self.member_seeds)

    @property
    def uses_map(self) -> bool:
        return self.model.use_graph or self.model.mask or self.model.verify_dfs

    def train_config(self, *, seed: int = 0, base: TrainConfig | None = None) -> TrainConfig:
        """``base`` (TrainConfig's defaults) with the row's own changes and ``seed``."""
        return replace(base or TrainConfig(), seed=seed, **self.train)


@dataclass(frozen=True)
class RetiredRow:
    """A row tried and not kept: gone from the code, its records shown as historical."""

    name: str
    title: str
    uses_map: bool = True


def _averaged(of: Row, name: str, title: str, *, seed_kinds: tuple[str, ...], priority: int
              ) -> Row:
    """A row that reuses the runs of ``of`` (and so its model, training and vectors)."""
    return replace(of, name=name, title=title, runs_of=of.name, seed_kinds=seed_kinds,
                   priority=priority)


_PAPER = ModelConfig()
# The paper's rows train with batch 64, not its 256: with 256, ours-mask-ordered made 29
# updates an epoch and reached only 8.4% dev EM after 6 epochs, so early stopping ended it
# far from the paper's figures; ~20 CPU epochs need the smaller batch's 4x more updates.
_PAPER_TRAIN = {"batch_size": 64}
# The edge pointer takes more, smaller steps: its loss is over a few candidate edges a step.
_EDGE_TRAIN = {"batch_size": 64, "max_epochs": 30, "patience": 4, "lr": 2e-3}
_EDGE = replace(_PAPER, decoder="edge", scheduled_sampling=False, dropout=0.3, cf_runs=True)


def _paper(name: str, title: str, priority: int, **changes: Any) -> Row:
    return Row(name, title, replace(_PAPER, **changes), _PAPER_TRAIN, paper=True,
               seed_kinds=KINDS, priority=priority)


_ROUTES = Row("edge-pointer-routes", "navplan edge pointer with the route memory",
              replace(_EDGE, route_memory=True), _EDGE_TRAIN, seed_kinds=("heldout",),
              priority=2)
# The same model, its word vectors started from a packaged pretrained table (needs the
# optional "pretrained" install).
_WORDPIECE = replace(_ROUTES, name="edge-pointer-wordpiece",
                     title="navplan edge pointer with the route memory, word-piece vectors",
                     embeddings="wordpiece", seed_kinds=KINDS, priority=0)
_AVERAGED = _averaged(_WORDPIECE, "edge-pointer-averaged",
                      "navplan edge pointer with the route memory, word-piece vectors, best "
                      "and last epochs averaged", seed_kinds=KINDS, priority=1)

# On fine-grained maps (maps-fine/): no cf self-loops to run, every cf an edge of its own;
# the largest map has 314 triplets, so the limit is raised to keep them all.
# Its folder stores the weights as int8 rows: 2.3 MB, not float16's 4.3 (half of that the
# map memory's 8,192 x 128 table). Stored so, edge-pointer-fine-averaged scores dev EM
# 83.88, against 83.68 in float16 (docs/fine-maps.md).
_FINE = Row("edge-pointer-fine", "navplan edge pointer on fine-grained maps (map memory)",
            replace(_EDGE, cf_runs=False, max_triplets=320), _EDGE_TRAIN, priority=13,
            fine_only=True, weights="int8")
# Its word vectors started from the packaged table, and trained also on chained examples
# (app.data.chaining): routes that enter a room and leave it again, which the dataset's
# routes never do, for directions that make a detour.
_FINE_CHAINED = replace(_FINE, name="edge-pointer-fine-chained",
                        title="navplan edge pointer on fine-grained maps, word-piece vectors, "
                              "3,000 chained examples", embeddings="wordpiece",
                        train={**_EDGE_TRAIN, "chained": 3000}, priority=14)

TABLE3: tuple[Row | RetiredRow, ...] = (
    _paper("baseline", "Baseline (seq2seq + DFS path verification)", 12, use_graph=False,
           mask=False, verify_dfs=True, scheduled_sampling=False),
    _paper("ablation", "Ablation (instruction only)", 9, use_graph=False, mask=False),
    _paper("ablation-mask", "Ablation with mask", 7, use_graph=False, mask=True),
    _paper("ours-nomask", "Ours without mask", 11, mask=False),
    _paper("ours-mask", "Ours with mask", 8, mask=True),
    _paper("ours-nomask-ordered", "Ours without mask, ordered triplets", 10, mask=False,
           ordered_triplets=True),
    _paper("ours-mask-ordered", "Ours with mask, ordered triplets", 6, mask=True,
           ordered_triplets=True),
    Row("edge-pointer", "navplan edge pointer (cf runs, map memory)", _EDGE, _EDGE_TRAIN,
        seed_kinds=("heldout",), priority=4),
    # Without the map memory: what the memory buys on seen maps, and costs on new ones.
    Row("edge-pointer-nomemory", "navplan edge pointer without the map memory",
        replace(_EDGE, memory_dropout=1.0), _EDGE_TRAIN, priority=5),
    _ROUTES,
    _WORDPIECE,
    # Two ways to make the run count read the words better, neither kept (docs/results.md).
    RetiredRow("edge-pointer-countatt", "navplan edge pointer with the route memory, "
               "word-piece vectors, the run count's own word attention"),
    RetiredRow("edge-pointer-countloss", "navplan edge pointer with the route memory, "
               "word-piece vectors, the run count also trained where the memory knows it"),
    _AVERAGED,
    _averaged(_ROUTES, "edge-pointer-routes-averaged", "navplan edge pointer with the route "
              "memory, best and last epochs averaged", seed_kinds=("heldout",), priority=3),
    _FINE,
    _FINE_CHAINED,
    _averaged(_FINE_CHAINED, "edge-pointer-fine-averaged", "navplan edge pointer on "
              "fine-grained maps, word-piece vectors, 3,000 chained examples, best and last "
              "epochs averaged", seed_kinds=(), priority=15),
    # One model of three seeds' runs (app.translator.models.ensemble), last: it needs them.
    replace(_AVERAGED, name="edge-pointer-ensemble",
            title="navplan ensemble of edge-pointer-averaged, seeds 0, 1 and 2 (the default "
                  "model)", runs_of=None, members=_AVERAGED.name, member_seeds=(0, 1, 2),
            seed_kinds=(), priority=16),
)

ROWS: Mapping[str, Row] = MappingProxyType({r.name: r for r in TABLE3 if isinstance(r, Row)})
"""Every row that runs, in report order."""
RETIRED: Mapping[str, RetiredRow] = MappingProxyType(
    {r.name: r for r in TABLE3 if isinstance(r, RetiredRow)})
MODELS: Mapping[str, ModelConfig] = MappingProxyType({n: r.model for n, r in ROWS.items()})
ROW_ORDER: tuple[str, ...] = tuple(sorted(ROWS, key=lambda n: ROWS[n].priority))
"""The order ``navplan table3`` works through its rows in."""

GROUPS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "all": tuple(n for n, r in ROWS.items() if not r.fine_only),
    # On fine-grained maps: the paper's rows and navplan's rows for those maps (the
    # place-level ones run cf loops, which fine maps do not have).
    "fine": tuple(n for n, r in ROWS.items() if r.paper or r.fine_only),
    "paper": tuple(n for n, r in ROWS.items() if r.paper),
    "navplan": tuple(n for n, r in ROWS.items() if not r.paper and not r.fine_only),
    **{f"seeds-{kind}": tuple(n for n, r in ROWS.items() if kind in r.seed_kinds)
       for kind in KINDS},
    # Seeds 1 and 2 on fine maps: the paper's best row, the two ablations, and the runs
    # of the fine-map default (edge-pointer-fine-averaged averages them).
    "seeds-fine": tuple(n for n in ROWS if n in {
        "ablation", "ablation-mask", "ours-mask-ordered", "edge-pointer-fine-chained"}),
})
"""Named sets of rows (``navplan table3 --group``), each in report order; ``seeds-full``
and ``seeds-heldout`` are the rows whose runs of that kind make table3-seeds repeats,
``seeds-fine`` those make table3-fine-seeds repeats on fine maps, both kinds."""


def row(name: str) -> Row:
    """The row called ``name``, with an error that lists the known rows."""
    if name in RETIRED:
        raise ConfigError(f"row {name!r} was tried and taken out of the code; its records "
                          "are historical")
    try:
        return ROWS[name]
    except KeyError:
        raise ConfigError(f"unknown row {name!r} (known: {', '.join(ROWS)})") from None


def default_rows(fine: bool) -> tuple[str, ...]:
    """What ``navplan table3`` runs without ``--rows`` or ``--group``: every row for its
    kind of map (``fine``: the fine-grained maps of ``--maps``)."""
    return GROUPS["fine" if fine else "all"]


def group(name: str) -> tuple[str, ...]:
    """The rows of a group, in report order."""
    try:
        return GROUPS[name]
    except KeyError:
        raise ConfigError(f"unknown row group {name!r} (known: {', '.join(GROUPS)})") from None


def check_table(table: tuple[Row | RetiredRow, ...]) -> None:
    """Raise ConfigError where rows of ``table`` do not fit together."""
    names = [r.name for r in table]
    if dupes := sorted({n for n in names if names.count(n) > 1}):
        raise ConfigError(f"rows named twice: {', '.join(dupes)}")
    rows = {r.name: r for r in table if isinstance(r, Row)}
    for r in rows.values():
        if bad := [k for k in r.seed_kinds if k not in KINDS]:
            raise ConfigError(f"{r.name}: seed_kinds takes {KINDS}, not {bad}")
        shared = rows.get(r.runs_of or r.members or "")
        if (r.runs_of or r.members) and shared is None:
            raise ConfigError(f"{r.name} reads the runs of a row not in the table")
        if shared is not None and (shared.model, dict(shared.train), shared.embeddings) != (
                r.model, dict(r.train), r.embeddings):
            raise ConfigError(f"{r.name} must train as {shared.name}, whose runs it reads")
        if r.runs_of and r.members:
            raise ConfigError(f"{r.name} is both an ensemble and an averaged row")


check_table(TABLE3)
