"""The translator's configuration: one frozen dataclass for the model, one for training.

The rows of the paper's Table 3 are settings of these two, one model class with
switches (:mod:`app.experiments.rows`). Saved configurations load back, also
those written before a field was retired (:data:`RETIRED_FIELDS`), as long as
they left it off.

>>> ModelConfig.from_dict(ModelConfig(mask=False).to_dict()) == ModelConfig(mask=False)
True
>>> ModelConfig.from_dict({"hiden": 3})
Traceback (most recent call last):
...
app.translator.config.ConfigError: unknown ModelConfig field(s): hiden
>>> ModelConfig.from_dict({"count_attention": False}) == ModelConfig()
True
>>> ModelConfig.from_dict({"count_attention": True})
Traceback (most recent call last):
...
app.translator.config.ConfigError: ModelConfig.count_attention is True, but the option was \
retired (the run count's own word attention, not kept); only its off value False loads
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from types import MappingProxyType
from typing import Any, Literal, TypeVar

from app.errors import InputError

__all__ = ["MAX_MEMBERS", "RETIRED_FIELDS", "ConfigError", "ModelConfig", "TrainConfig"]

MAX_MEMBERS = 8  # the most members an ensemble (and an ensemble folder) may hold


class ConfigError(InputError):
    """A configuration value or a saved configuration cannot be used."""


C = TypeVar("C", "ModelConfig", "TrainConfig")

RETIRED_FIELDS: Mapping[str, tuple[Any, str]] = MappingProxyType({
    "count_attention": (False, "the run count's own word attention, not kept"),
    "free_count_loss": (0.0, "a loss on the run count where the route memory knows it, "
                             "not kept"),
})
"""ModelConfig fields taken out, each with its off value and what it was. Model folders and
run records written before still hold them, off: such a field is dropped on load, and one
that is on is refused (the code that ran it is gone)."""


def _without_retired(data: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(data)
    for name, (off, what) in RETIRED_FIELDS.items():
        if name in out:
            value = out.pop(name)
            if value != off or isinstance(value, bool) != isinstance(off, bool):
                raise ConfigError(f"ModelConfig.{name} is {value!r}, but the option was "
                                  f"retired ({what}); only its off value {off!r} loads")
    return out


def _from_dict(cls: type[C], data: Mapping[str, Any]) -> C:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{cls.__name__} must be a mapping, got {type(data).__name__}")
    if cls is ModelConfig:
        data = _without_retired(data)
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
    edge_attention: Literal["additive", "dot"] = "additive"  # edge decoder: the decoder's
    # attention over the edges, Bahdanau's (a tanh over every edge each step) or a scaled
    # dot product of its state with each edge's key (benchmarks/attention_cost.py)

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
        if self.edge_attention not in ("additive", "dot"):
            raise ConfigError("ModelConfig.edge_attention must be 'additive' or 'dot', "
                              f"got {self.edge_attention!r}")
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

    batch_size: int = 256  # the paper's best batch size (Sec. 6.3); the rows take 64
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
    chained: int = 0  # this many chained examples (app.data.chaining) join the training set

    def __post_init__(self) -> None:
        for name in ("batch_size", "max_epochs", "min_epochs", "num_threads",
                     "eval_batch_size", "ss_ramp_epochs", "min_word_count", "bucket"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"TrainConfig.{name} must be a positive integer, got {value!r}")
        if not isinstance(self.chained, int) or self.chained < 0:
            raise ConfigError(f"TrainConfig.chained must be >= 0, got {self.chained!r}")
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
        >>> TrainConfig().sampling_prob(9, ModelConfig(scheduled_sampling=False))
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
