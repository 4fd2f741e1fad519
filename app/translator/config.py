"""The translator's configuration: one frozen dataclass for the model, one for training.

The seven rows of the paper's Table 3 are named presets of :class:`ModelConfig`
(:data:`ROWS`), so that they are one model class with switches, not seven copies.

>>> ROWS["ours-mask-ordered"].mask, ROWS["ours-mask-ordered"].ordered_triplets
(True, True)
>>> ModelConfig.from_dict(ROWS["baseline"].to_dict()) == ROWS["baseline"]
True
>>> ModelConfig.from_dict({"hiden": 3})
Traceback (most recent call last):
...
app.translator.config.ConfigError: unknown ModelConfig field(s): hiden
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Literal, TypeVar

__all__ = ["ROWS", "ROW_EMBEDDINGS", "ROW_ENSEMBLES", "ROW_RUNS", "ROW_TITLES", "ROW_TRAIN",
           "ConfigError", "ModelConfig", "TrainConfig", "row_averaged", "row_config",
           "row_embeddings", "row_ensemble", "row_runs", "row_train_config"]


class ConfigError(ValueError):
    """A configuration value or a saved configuration cannot be used."""


C = TypeVar("C", "ModelConfig", "TrainConfig")


def _from_dict(cls: type[C], data: Mapping[str, Any]) -> C:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{cls.__name__} must be a mapping, got {type(data).__name__}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"unknown {cls.__name__} field(s): {', '.join(unknown)}")
    try:
        return cls(**dict(data))
    except TypeError as err:
        raise ConfigError(f"{cls.__name__}: {err}") from err


@dataclass(frozen=True)
class ModelConfig:
    """Architecture switches and sizes (Sec. 4 and 6.3 of the paper)."""

    decoder: Literal["behavior", "edge"] = "behavior"  # behavior: the paper's; edge: pointer model
    use_graph: bool = True  # False gives the Ablation rows: the instruction is the only input
    mask: bool = True  # the output mask of Eq. 8, in training and in decoding
    ordered_triplets: bool = False  # the start node's triplets first (the "ordered" rows)
    verify_dfs: bool = False  # Baseline: DFS path verification changing up to 3 behaviors
    verify_max_changes: int = 3  # how many behaviors the verification may change
    scheduled_sampling: bool = True  # the paper uses it for every row except the baseline
    word_dim: int = 100  # GloVe-sized word vectors (Sec. 4, embed layer)
    graph_dim: int = 100  # per triplet component; an embedding is one-hot times a matrix
    hidden: int = 128  # H, the hidden size of every GRU (Sec. 6.3)
    dropout: float = 0.5  # after the encoders and after the FC layer (Sec. 6.3)
    max_words: int = 150  # instructions are truncated to this many tokens (Sec. 6.3)
    max_triplets: int = 300  # maps are truncated to this many triplets (Sec. 6.3)
    max_decode_steps: int = 30  # decoding stops here if no stop symbol came (longest plan: 22)
    freeze_embeddings: bool = False  # keep loaded GloVe vectors fixed instead of fine-tuning
    cf_runs: bool = False  # edge decoder: pick each run of cf loops with the edge that ends it
    memory_dropout: float = 0.25  # edge decoder: share of training examples without the map
    # memory; 1.0 turns the memory off (the model then plans every map as a new one)
    route_memory: bool = False  # edge decoder with cf_runs: cf counts between the entry and
    # exit edges of a corridor, remembered from training routes (app.translator.models.routes)
    count_attention: bool = False  # edge decoder with cf_runs: the run count reads the words
    # through an attention of its own, not only the one that chooses the edge
    free_count_loss: float = 0.0  # route memory: weight of a second loss on the gold count
    # as the words alone predict it, also where the memory knows (and so forces) the count

    def __post_init__(self) -> None:
        if self.decoder not in ("behavior", "edge"):
            raise ConfigError(f"decoder must be 'behavior' or 'edge', got {self.decoder!r}")
        for name in ("word_dim", "graph_dim", "hidden", "max_words", "max_triplets",
                     "max_decode_steps"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"ModelConfig.{name} must be a positive integer, got {value!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"ModelConfig.dropout must be in [0, 1), got {self.dropout!r}")
        if not 0.0 <= self.memory_dropout <= 1.0:
            raise ConfigError("ModelConfig.memory_dropout must be in [0, 1], "
                              f"got {self.memory_dropout!r}")
        if not 0 <= self.verify_max_changes <= 5:
            raise ConfigError("ModelConfig.verify_max_changes must be 0..5, "
                              f"got {self.verify_max_changes!r}")
        if self.route_memory and not (self.decoder == "edge" and self.cf_runs):
            raise ConfigError("route_memory needs the edge decoder with cf_runs")
        if not 0.0 <= self.free_count_loss <= 10.0:
            raise ConfigError("ModelConfig.free_count_loss must be in [0, 10], "
                              f"got {self.free_count_loss!r}")
        if self.free_count_loss and not self.route_memory:
            raise ConfigError("free_count_loss needs the route memory (without it no count "
                              "is forced)")
        if self.count_attention and not (self.decoder == "edge" and self.cf_runs):
            raise ConfigError("count_attention needs the edge decoder with cf_runs")
        if self.decoder == "edge" and not self.use_graph:
            raise ConfigError("an edge-pointing decoder needs the graph (use_graph=True)")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModelConfig:
        return _from_dict(cls, data)


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings; everything random derives from ``seed``."""

    batch_size: int = 256  # the paper's best batch size (Sec. 6.3); see ROW_TRAIN
    lr: float = 2e-3  # Adam learning rate; 1e-3 learned too slowly for the CPU budget
    weight_decay: float = 0.0  # L2 penalty of Adam
    grad_clip: float = 5.0  # clip the gradient norm: GRUs on long inputs can blow up
    max_epochs: int = 20  # upper bound, set by the CPU budget (about a minute of CPU an epoch)
    patience: int = 4  # stop after this many epochs without a better dev EM
    min_epochs: int = 5  # never stop before this many epochs (scheduled sampling warms up)
    scheduled_sampling: bool = True  # Bengio et al. 2015; a row can switch it off
    ss_max: float = 0.25  # the largest probability of feeding the model its own prediction
    ss_ramp_epochs: int = 8  # the probability rises linearly from 0 to ss_max over these
    seed: int = 0  # parameter init, dropout, batch order and sampling all derive from it
    num_threads: int = 1  # torch.set_num_threads; 2 threads on 2 shared cores ran far slower
    bucket: int = 8  # sort chunks of this many batches by length: less padding, same epoch
    eval_batch_size: int = 512  # dev decoding batch (no gradients, so larger is fine)
    min_word_count: int = 1  # words seen fewer times in train map to <unk>

    def __post_init__(self) -> None:
        for name in ("batch_size", "max_epochs", "min_epochs", "num_threads",
                     "eval_batch_size", "ss_ramp_epochs", "min_word_count", "bucket"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"TrainConfig.{name} must be a positive integer, got {value!r}")
        if not isinstance(self.patience, int) or self.patience < 0:
            raise ConfigError(f"TrainConfig.patience must be >= 0, got {self.patience!r}")
        if self.lr <= 0:
            raise ConfigError(f"TrainConfig.lr must be positive, got {self.lr!r}")
        if not 0.0 <= self.ss_max <= 1.0:
            raise ConfigError(f"TrainConfig.ss_max must be in [0, 1], got {self.ss_max!r}")

    def sampling_prob(self, epoch: int, model: ModelConfig) -> float:
        """Scheduled sampling: linear ramp over epochs, 0 when either config switches it off.

        >>> TrainConfig(ss_max=0.2, ss_ramp_epochs=4).sampling_prob(2, ModelConfig())
        0.1
        >>> TrainConfig().sampling_prob(9, ROWS["baseline"])
        0.0
        """
        if not (self.scheduled_sampling and model.scheduled_sampling):
            return 0.0
        return round(self.ss_max * min(1.0, epoch / self.ss_ramp_epochs), 6)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        return _from_dict(cls, data)


_PAPER = ModelConfig()
ROWS: dict[str, ModelConfig] = {
    "baseline": replace(_PAPER, use_graph=False, mask=False, verify_dfs=True,
                        scheduled_sampling=False),
    "ablation": replace(_PAPER, use_graph=False, mask=False),
    "ablation-mask": replace(_PAPER, use_graph=False, mask=True),
    "ours-nomask": replace(_PAPER, mask=False),
    "ours-mask": replace(_PAPER, mask=True),
    "ours-nomask-ordered": replace(_PAPER, mask=False, ordered_triplets=True),
    "ours-mask-ordered": replace(_PAPER, mask=True, ordered_triplets=True),
}
"""Table 3 of the paper, one preset per row, and navplan's own model (``edge-pointer``)."""

ROWS["edge-pointer"] = replace(_PAPER, decoder="edge", scheduled_sampling=False, dropout=0.3,
                               cf_runs=True)
# The same without the map memory: what the memory buys on seen maps, and costs on new ones.
ROWS["edge-pointer-nomemory"] = replace(ROWS["edge-pointer"], memory_dropout=1.0)

# Training settings that differ from TrainConfig's defaults, per row. The edge pointer
# takes more, smaller steps: its loss is over a few candidate edges per step.
ROWS["edge-pointer-routes"] = replace(ROWS["edge-pointer"], route_memory=True)
# The same model, its word vectors started from a packaged pretrained table
# (ROW_EMBEDDINGS; needs the optional "pretrained" install).
ROWS["edge-pointer-wordpiece"] = ROWS["edge-pointer-routes"]
ROW_EMBEDDINGS: dict[str, str] = {"edge-pointer-wordpiece": "wordpiece"}
# The same again, the run count reading the words through its own attention: the count
# cue ("the third door") need not be where the choice of the door looks.
ROWS["edge-pointer-countatt"] = replace(ROWS["edge-pointer-wordpiece"], count_attention=True)
ROW_EMBEDDINGS["edge-pointer-countatt"] = "wordpiece"
# The same as edge-pointer-wordpiece, its run count also trained where the route memory
# forces it: a forced count passes no gradient, so the count the words give is otherwise
# learned only from the runs the memory does not know.
ROWS["edge-pointer-countloss"] = replace(ROWS["edge-pointer-wordpiece"], free_count_loss=1.0)
ROW_EMBEDDINGS["edge-pointer-countloss"] = "wordpiece"
# The same runs again, finished differently: the final weights are the mean of the run's
# best and last epochs (app.translator.training.averaging). Such a row shares the run folders of the
# row ROW_RUNS names, so it costs no training, and it takes that row's model, training
# settings and word vectors (below), so that the runs it reads are its own.
ROW_RUNS: dict[str, str] = {"edge-pointer-averaged": "edge-pointer-wordpiece",
                            "edge-pointer-routes-averaged": "edge-pointer-routes"}

ROW_TRAIN: dict[str, dict[str, Any]] = {
    "edge-pointer": {"batch_size": 64, "max_epochs": 30, "patience": 4, "lr": 2e-3},
}
# The paper's rows also train with batch 64. With the paper's 256, ours-mask-ordered made
# 29 updates an epoch and reached only 8.4% dev EM after 6 epochs (best of epochs 1-6:
# 0.0, 3.4, 8.4, 6.3, 6.5, 4.3), so early stopping ended it far from the paper's figures;
# a budget of ~20 CPU epochs needs the smaller batch's four times as many updates.
for _row, _config in ROWS.items():
    if _config.decoder == "behavior":
        ROW_TRAIN[_row] = {"batch_size": 64}
ROW_TRAIN["edge-pointer-nomemory"] = dict(ROW_TRAIN["edge-pointer"])
ROW_TRAIN["edge-pointer-routes"] = dict(ROW_TRAIN["edge-pointer"])
ROW_TRAIN["edge-pointer-wordpiece"] = dict(ROW_TRAIN["edge-pointer"])
ROW_TRAIN["edge-pointer-countatt"] = dict(ROW_TRAIN["edge-pointer"])
ROW_TRAIN["edge-pointer-countloss"] = dict(ROW_TRAIN["edge-pointer"])
for _row, _runs_of in ROW_RUNS.items():
    ROWS[_row] = ROWS[_runs_of]
    ROW_TRAIN[_row] = dict(ROW_TRAIN[_runs_of])
    if _runs_of in ROW_EMBEDDINGS:
        ROW_EMBEDDINGS[_row] = ROW_EMBEDDINGS[_runs_of]

# One model from one row's runs of several seeds (app.translator.models.ensemble): it trains
# nothing of its own, and its one record sits under seed 0 of its own folder.
ROW_ENSEMBLES: dict[str, tuple[str, tuple[int, ...]]] = {
    "edge-pointer-ensemble": ("edge-pointer-averaged", (0, 1, 2)),
}
for _row, (_member, _) in ROW_ENSEMBLES.items():
    ROWS[_row] = ROWS[_member]
    ROW_TRAIN[_row] = dict(ROW_TRAIN[_member])

ROW_TITLES: dict[str, str] = {
    "baseline": "Baseline (seq2seq + DFS path verification)",
    "ablation": "Ablation (instruction only)",
    "ablation-mask": "Ablation with mask",
    "ours-nomask": "Ours without mask",
    "ours-mask": "Ours with mask",
    "ours-nomask-ordered": "Ours without mask, ordered triplets",
    "ours-mask-ordered": "Ours with mask, ordered triplets",
    "edge-pointer": "navplan edge pointer (cf runs, map memory)",
    "edge-pointer-nomemory": "navplan edge pointer without the map memory",
    "edge-pointer-routes": "navplan edge pointer with the route memory",
    "edge-pointer-wordpiece": "navplan edge pointer with the route memory, word-piece vectors",
    "edge-pointer-countatt": "navplan edge pointer with the route memory, word-piece vectors, "
                             "the run count's own word attention",
    "edge-pointer-countloss": "navplan edge pointer with the route memory, word-piece vectors, "
                              "the run count also trained where the memory knows it",
    "edge-pointer-averaged": "navplan edge pointer with the route memory, word-piece vectors, "
                             "best and last epochs averaged",
    "edge-pointer-routes-averaged": "navplan edge pointer with the route memory, best and "
                                    "last epochs averaged",
    "edge-pointer-ensemble": "navplan ensemble of edge-pointer-averaged, seeds 0, 1 and 2 "
                             "(the default model)",
}


def row_runs(name: str) -> str:
    """The row whose training runs ``name`` uses: itself, or the one ROW_RUNS names."""
    row_config(name)
    return ROW_RUNS.get(name, name)


def row_averaged(name: str) -> bool:
    """Whether the row's final weights average its run's best and last epochs."""
    return row_runs(name) != name


def row_ensemble(name: str) -> tuple[str, tuple[int, ...]] | None:
    """The (row, seeds) whose runs an ensemble row joins; None for a row that trains."""
    row_config(name)
    return ROW_ENSEMBLES.get(name)


def row_embeddings(name: str) -> str | None:
    """How a row's word vectors start: ``None`` (learned from scratch) or a
    :func:`app.translator.train.load_embeddings` spec such as ``"wordpiece"``."""
    row_config(name)
    return ROW_EMBEDDINGS.get(name)


def row_train_config(name: str, *, seed: int = 0, base: TrainConfig | None = None
                     ) -> TrainConfig:
    """The training settings of a row: ``base`` (defaults) with the row's own changes."""
    row_config(name)
    return replace(base or TrainConfig(), seed=seed, **ROW_TRAIN.get(name, {}))


def row_config(name: str) -> ModelConfig:
    """The preset for a Table 3 row, with an error that lists the known rows."""
    try:
        return ROWS[name]
    except KeyError:
        raise ConfigError(f"unknown row {name!r} (known: {', '.join(ROWS)})") from None
