"""The driving policy: a 4-8-16-1 tanh network with 201 parameters.

No back-propagation: the emitters search the flat parameter vector directly.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["LAYER_SIZES", "PARAM_DIM", "TanhPolicy"]

#: Input, hidden and output widths (the paper's two hidden layers of 8 and 16).
LAYER_SIZES = (4, 8, 16, 1)
#: Number of weights and biases: 4*8+8 + 8*16+16 + 16*1+1.
PARAM_DIM = sum(a * b + b for a, b in itertools.pairwise(LAYER_SIZES))


class TanhPolicy:
    """A flat ``(201,)`` parameter vector as layers, mapping features to steering.

    Layer ``l`` uses the next ``fan_in * fan_out`` values as its weight matrix (row
    major, ``(fan_in, fan_out)``) followed by ``fan_out`` biases; every layer,
    the last included, applies ``tanh``, so the output lies in ``[-1, 1]``.
    """

    def __init__(self, params: np.ndarray) -> None:
        params = np.asarray(params, dtype=np.float64)
        if params.shape != (PARAM_DIM,):
            raise ValueError(
                f"params has shape {params.shape}; expected ({PARAM_DIM},)."
            )
        self.layers: list[tuple[np.ndarray, np.ndarray]] = []
        start = 0
        for fan_in, fan_out in itertools.pairwise(LAYER_SIZES):
            weights = params[start : start + fan_in * fan_out].reshape(fan_in, fan_out)
            start += fan_in * fan_out
            self.layers.append((weights, params[start : start + fan_out]))
            start += fan_out

    def __call__(self, features: np.ndarray) -> float:
        """Steering in ``[-1, 1]`` for ``(4,)`` normalised features."""
        h = features
        for weights, bias in self.layers:
            h = np.tanh(h @ weights + bias)
        return float(h[0])

    def steer_many(self, features: np.ndarray) -> np.ndarray:
        """``(T,)`` steering of ``(T, 4)`` features at once (``(1,)`` for one)."""
        h = np.atleast_2d(features)
        for weights, bias in self.layers:
            h = np.tanh(h @ weights + bias)
        return h[:, 0]
