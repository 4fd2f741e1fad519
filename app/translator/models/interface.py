"""The interface every translator model follows, and the one place models are built.

A model is a ``torch.nn.Module`` constructed as ``Model(config, featurizer,
embeddings=None)`` that implements :class:`PlanModel`:

- ``forward(batch, *, sampling_prob=0.0, generator=None) -> (logits, loss)``:
  training with teacher forcing; with probability ``sampling_prob`` a step is
  fed the model's own sampled prediction (scheduled sampling, drawn from
  ``generator``). ``logits`` is ``(B, S, V)``; ``loss`` a scalar. The targets are
  ``batch.target_behaviors`` (behavior decoders) or ``batch.target_edges``
  (edge-pointing decoders, V = 1 + L).
- ``decode(batch, *, beam_size=1) -> list[Decoded]`` under ``torch.no_grad``.
- Optionally ``encode_graph(batch) -> Tensor (B, L, D)`` and
  ``decode(batch, beam_size=..., graph_encoding=...)`` when the graph encoding
  does not depend on the instruction, so that callers can cache it per map and
  start (:class:`app.translator.api.Translator` does).

``config.decoder == "edge"`` builds ``EdgePointerModel`` from
``app.translator.models.edge_pointer`` (imported only then).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import torch

from app.translator.config import ModelConfig
from app.translator.errors import ModelBuildError

if TYPE_CHECKING:
    from app.translator.batch import Batch
    from app.translator.decoding.decoded import Decoded
    from app.translator.featurizer import Featurizer

__all__ = ["PlanModel", "build_model"]

POINTER_MODULE = "app.translator.models.edge_pointer"
POINTER_CLASS = "EdgePointerModel"


@runtime_checkable
class PlanModel(Protocol):
    config: ModelConfig

    def forward(self, batch: Batch, *, sampling_prob: float = 0.0,
                generator: torch.Generator | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]: ...

    def decode(self, batch: Batch, *, beam_size: int = 1) -> list[Decoded]: ...


def build_model(config: ModelConfig, featurizer: Featurizer,
                embeddings: torch.Tensor | None = None) -> torch.nn.Module:
    """The model class the config names, freshly initialised (seed the RNG before)."""
    if config.decoder == "behavior":
        from app.translator.models.seq2plan import Seq2Plan
        return Seq2Plan(config, featurizer, embeddings)
    try:
        module = importlib.import_module(POINTER_MODULE)
    except ModuleNotFoundError as err:
        raise ModelBuildError(f"decoder 'edge' needs {POINTER_MODULE}, which is not "
                              f"available: {err}") from err
    cls = getattr(module, POINTER_CLASS, None)
    if cls is None:
        raise ModelBuildError(f"{POINTER_MODULE} has no class {POINTER_CLASS}")
    model: torch.nn.Module = cls(config, featurizer, embeddings)
    return model
