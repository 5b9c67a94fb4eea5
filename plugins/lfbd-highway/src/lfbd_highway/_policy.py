"""The driving policy: a 4-8-16-1 tanh network with 201 parameters.

No back-propagation: the emitters search the flat parameter vector directly.
"""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np

__all__ = ["LAYER_SIZES", "PARAM_DIM", "TanhPolicy"]

#: Input, hidden and output widths (the paper's two hidden layers of 8 and 16).
LAYER_SIZES = (4, 8, 16, 1)
#: Number of weights and biases: 4*8+8 + 8*16+16 + 16*1+1.
PARAM_DIM = sum(a * b + b for a, b in itertools.pairwise(LAYER_SIZES))
_WIDEST = max(LAYER_SIZES)


class TanhPolicy:
    """A flat ``(201,)`` parameter vector as layers, mapping features to steering.

    Layer ``l`` uses the next ``fan_in * fan_out`` values as its weight matrix (row
    major, ``(fan_in, fan_out)``) followed by ``fan_out`` biases; every layer,
    the last included, applies ``tanh``, so the output lies in ``[-1, 1]``.

    The forward pass is one compiled loop over the flat vector (about 1 µs for one
    state, where NumPy's three small matrix products take 13 µs): highway-env asks
    for one action per step, so the policy is a large share of an episode.
    """

    def __init__(self, params: np.ndarray) -> None:
        params = np.asarray(params, dtype=np.float64)
        if params.shape != (PARAM_DIM,):
            raise ValueError(
                f"params has shape {params.shape}; expected ({PARAM_DIM},)."
            )
        self.params = np.ascontiguousarray(params)
        self._out = np.empty(1)

    def __call__(self, features: np.ndarray) -> float:
        """Steering in ``[-1, 1]`` for ``(4,)`` normalised features."""
        features = np.asarray(features, dtype=np.float64).reshape(1, 4)
        _forward(self.params, features, self._out)
        return float(self._out[0])

    def steer_many(self, features: np.ndarray) -> np.ndarray:
        """``(T,)`` steering of ``(T, 4)`` features at once (``(1,)`` for one)."""
        features = np.ascontiguousarray(np.atleast_2d(features), dtype=np.float64)
        out = np.empty(len(features))
        _forward(self.params, features, out)
        return out


@numba.njit(cache=True)
def _forward(theta, features, out):  # pragma: no cover - compiled
    # For each row: h = tanh(h @ weights + bias), layer by layer, each sum taken in
    # input order.
    h = np.empty(_WIDEST)
    z = np.empty(_WIDEST)
    for row in range(features.shape[0]):
        for i in range(LAYER_SIZES[0]):
            h[i] = features[row, i]
        start = 0
        for layer in range(len(LAYER_SIZES) - 1):
            fan_in, fan_out = LAYER_SIZES[layer], LAYER_SIZES[layer + 1]
            for j in range(fan_out):
                total = 0.0
                for i in range(fan_in):
                    total += h[i] * theta[start + i * fan_out + j]
                z[j] = total
            start += fan_in * fan_out
            for j in range(fan_out):
                h[j] = math.tanh(z[j] + theta[start + j])
            start += fan_out
        out[row] = h[0]
