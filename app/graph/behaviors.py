"""The decoders' output vocabulary and the masking constant (torch-free).

>>> OUTPUT_VOCAB[STOP], BEHAVIOR_INDEX["cf"] == OUTPUT_VOCAB.index("cf")
('<stop>', True)
"""

from __future__ import annotations

from app.maps.schema import BEHAVIORS

__all__ = ["BEHAVIOR_INDEX", "NEG_INF", "N_BEHAVIORS", "OUTPUT_VOCAB", "STOP"]

OUTPUT_VOCAB: tuple[str, ...] = ("<stop>", *BEHAVIORS)
STOP = 0
N_BEHAVIORS = len(OUTPUT_VOCAB)  # the stop symbol and every behavior
BEHAVIOR_INDEX = {b: i for i, b in enumerate(OUTPUT_VOCAB)}
NEG_INF = -1e9  # added to logits of masked choices; finite so that no softmax gives NaN
