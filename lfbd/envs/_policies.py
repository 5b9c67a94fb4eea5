"""Batched feed-forward policies: many parameter vectors, one matmul per layer.

The emitters search flat parameter vectors directly (no back-propagation), so a policy
is only a layout: how a ``(param_dim,)`` vector becomes weight matrices and biases, and
how observations flow through them. Every policy of a batch has its own weights; one
forward pass of ``n`` policies on ``n`` observations is one batched matrix product
(``(n, 1, fan_in) @ (n, fan_in, fan_out)``) per layer.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np


class BatchedMLP:
    """A ``tanh`` multi-layer perceptron whose weights are a flat parameter vector.

    Layer ``l`` takes the next ``fan_in * fan_out`` values of the vector as its weight
    matrix (row major, ``(fan_in, fan_out)``) and then ``fan_out`` biases. Hidden
    layers apply ``tanh``; the output layer applies ``tanh`` when ``squash_output``
    (continuous actions in ``[-1, 1]``) and nothing otherwise (logits). With no hidden
    layer it is a linear policy.

    Args:
        layer_sizes: Widths from input to output, e.g. ``(2, 8, 1)``; at least two.
        squash_output: Whether the output layer applies ``tanh``.
    """

    def __init__(self, layer_sizes: Sequence[int], *, squash_output: bool) -> None:
        sizes = tuple(int(s) for s in layer_sizes)
        if len(sizes) < 2 or min(sizes) < 1:
            raise ValueError(
                f"layer_sizes {list(layer_sizes)} needs an input and an output width, "
                "all at least 1."
            )
        self.layer_sizes = sizes
        self.squash_output = squash_output
        #: Length of the flat parameter vector: weights and biases of every layer.
        self.param_dim = sum(a * b + b for a, b in itertools.pairwise(sizes))

    def unpack(self, params: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Splits ``(n, param_dim)`` parameters into per-layer ``(weights, biases)``
        of shapes ``(n, fan_in, fan_out)`` and ``(n, fan_out)``."""
        params = np.asarray(params, dtype=np.float64)
        if params.ndim != 2 or params.shape[1] != self.param_dim:
            raise ValueError(
                f"params has shape {params.shape}; expected (n, {self.param_dim})."
            )
        n = len(params)
        layers = []
        start = 0
        for fan_in, fan_out in itertools.pairwise(self.layer_sizes):
            weights = params[:, start : start + fan_in * fan_out]
            start += fan_in * fan_out
            biases = params[:, start : start + fan_out]
            start += fan_out
            layers.append((weights.reshape(n, fan_in, fan_out), biases))
        return layers

    def forward(
        self, layers: list[tuple[np.ndarray, np.ndarray]], inputs: np.ndarray
    ) -> np.ndarray:
        """Outputs ``(n, output_width)`` of ``n`` policies
        ([`unpack()`][lfbd.envs.BatchedMLP.unpack]) on their
        ``(n, input_width)`` inputs, policy ``i`` on row ``i``."""
        h = np.asarray(inputs, dtype=np.float64)
        last = len(layers) - 1
        for index, (weights, biases) in enumerate(layers):
            h = np.matmul(h[:, None, :], weights)[:, 0, :] + biases
            if index < last or self.squash_output:
                h = np.tanh(h)
        return h
