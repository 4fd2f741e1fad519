"""How a state dict is stored in ``weights.pt``: every float tensor in float16, or, for
``int8``, each large matrix as int8 rows with one float32 scale per row.

A row is quantized symmetrically: ``scale = max|row| / 127`` and ``q = round(row / scale)``,
so every weight is off by at most half a step of its own row. The scale of row ``name``
sits under ``name:scale``; a colon never appears in a parameter's name.

>>> import torch
>>> w = {"m": torch.tensor([[0.5, -1.0], [2.0, 0.0]]), "b": torch.tensor([1.0, 2.0])}
>>> stored = pack(w, "int8", min_elements=1)
>>> stored["m"].dtype, stored["b"].dtype
(torch.int8, torch.float16)
>>> bool((unpack(stored)["m"] - w["m"]).abs().max() <= 1 / 254)
True
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from app.translator.store.files import WEIGHTS_DTYPES as DTYPES

__all__ = ["DTYPES", "MIN_ELEMENTS", "SCALE", "pack", "unpack"]

MIN_ELEMENTS = 4096  # smaller tensors stay float16: their scales would cost more than they save
SCALE = ":scale"
_STEPS = 127


def _rows(t: torch.Tensor) -> torch.Tensor:
    return t.reshape(t.shape[0], -1).float()


def pack(state: Mapping[str, torch.Tensor], dtype: str, *,
         min_elements: int = MIN_ELEMENTS) -> dict[str, torch.Tensor]:
    """The tensors to save for ``dtype`` (one of :data:`DTYPES`)."""
    if dtype not in DTYPES:
        raise ValueError(f"weights dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
    out: dict[str, torch.Tensor] = {}
    for name, t in state.items():
        if not t.is_floating_point():
            out[name] = t
        elif dtype == "int8" and t.dim() >= 2 and t.numel() >= min_elements:
            rows = _rows(t)
            scale = rows.abs().amax(dim=1) / _STEPS
            scale = torch.where(scale > 0, scale, torch.ones_like(scale))
            out[name] = (rows / scale[:, None]).round().clamp(-_STEPS, _STEPS).to(
                torch.int8).reshape(t.shape)
            out[name + SCALE] = scale
        else:
            out[name] = t.half()
    return out


def unpack(stored: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The float32 state dict that :func:`pack` stored; a scale without its matrix, or an
    int8 matrix without its scale, is a ``ValueError`` naming the tensor."""
    out: dict[str, torch.Tensor] = {}
    for name, t in stored.items():
        if name.endswith(SCALE):
            if name[: -len(SCALE)] not in stored:
                raise ValueError(f"weights.pt has the scale {name!r} but no tensor for it")
            continue
        if t.dtype == torch.int8:
            scale = stored.get(name + SCALE)
            if scale is None or scale.shape != (t.shape[0],):
                raise ValueError(f"weights.pt has the int8 tensor {name!r} without a scale "
                                 f"of {t.shape[0]} rows")
            out[name] = (_rows(t) * scale.float()[:, None]).reshape(t.shape)
        else:
            out[name] = t.float() if t.is_floating_point() else t
    return out
