"""Numerics for placing boxes: stress majorization and overlap removal.

>>> import numpy as np
>>> pos = stress_layout(np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 0.0]]))
>>> round(float(np.linalg.norm(pos[0] - pos[2])), 2)
2.0
>>> separate(np.zeros((2, 2)), np.ones((2, 2)), 0.0).round(1).tolist()
[[-1.0, 0.0], [1.0, 0.0]]
"""

from __future__ import annotations

import numpy as np

__all__ = ["min_scale", "separate", "stress_layout"]


def min_scale(pos: np.ndarray, half: np.ndarray, gap: float) -> float:
    """Smallest scale at which no two boxes (centres ``pos``, half sizes ``half``) overlap."""
    n = len(pos)
    if n < 2:
        return 0.0
    best = 0.0
    for i in range(n - 1):  # row by row keeps memory linear in n
        d = np.abs(pos[i + 1:] - pos[i])  # (n-i-1, 2)
        need = half[i + 1:] + half[i] + gap  # (n-i-1, 2)
        with np.errstate(divide="ignore"):
            per_axis = np.where(d > 1e-12, need / np.maximum(d, 1e-12), np.inf)
        best = max(best, float(per_axis.min(axis=1).max()))
    return best


def stress_layout(dist: np.ndarray, iterations: int = 300) -> np.ndarray:
    """Stress majorization (Gansner et al. 2004) from a classical-MDS start: ``(n, 2)``."""
    n = len(dist)
    if n == 1:
        return np.zeros((1, 2))
    sq = dist ** 2
    centre = np.eye(n) - 1.0 / n
    vals, vecs = np.linalg.eigh(-0.5 * centre @ sq @ centre)
    pos = vecs[:, -2:][:, ::-1] * np.sqrt(np.maximum(vals[-2:][::-1], 1e-6))  # (n, 2)
    pos += 1e-3 * np.stack([np.cos(np.arange(n)), np.sin(np.arange(n))], axis=1)
    for axis in range(2):  # eigenvectors have no sign of their own: fix one
        if pos[np.argmax(np.abs(pos[:, axis])), axis] < 0:
            pos[:, axis] *= -1
    weight = np.where(dist > 0, 1.0 / np.maximum(dist, 1e-9) ** 2, 0.0)  # (n, n)
    for _ in range(iterations):
        diff = pos[:, None, :] - pos[None, :, :]  # (n, n, 2)
        norm = np.linalg.norm(diff, axis=2)  # (n, n)
        ratio = np.where(norm > 1e-9, dist / np.maximum(norm, 1e-9), 0.0)
        target = pos[None, :, :] + ratio[:, :, None] * diff  # (n, n, 2)
        pos = (weight[:, :, None] * target).sum(1) / weight.sum(1, keepdims=True)
    return pos


def separate(pos: np.ndarray, half: np.ndarray, gap: float, rounds: int = 300) -> np.ndarray:
    """Push overlapping boxes apart along their axis of least overlap ``(H, 2)``."""
    n = len(pos)
    pos = pos.copy()
    later = np.arange(n)[None, :] > np.arange(n)[:, None]  # (H, H): j after i
    for _ in range(rounds):
        d = pos[None, :, :] - pos[:, None, :]  # (H, H, 2): from i to j
        over = half[:, None, :] + half[None, :, :] + gap - np.abs(d)  # (H, H, 2)
        hit = (over > 0).all(axis=2) & ~np.eye(n, dtype=bool)  # (H, H)
        if not hit.any():
            break
        axis = np.argmin(over, axis=2)  # (H, H)
        amount = np.take_along_axis(over, axis[..., None], axis=2)[..., 0]  # (H, H)
        along = np.take_along_axis(d, axis[..., None], axis=2)[..., 0]  # (H, H)
        sign = np.where(along > 0, 1.0, np.where(along < 0, -1.0, np.where(later, 1.0, -1.0)))
        push = np.zeros_like(d)  # (H, H, 2): how far j moves away from i
        rows, cols = np.nonzero(hit)
        push[rows, cols, axis[rows, cols]] = sign[rows, cols] * amount[rows, cols] * 0.5
        pos += push.sum(axis=0)
    return pos
