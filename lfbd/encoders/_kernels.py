"""Fused numba kernel for mixture assignment over a batch of trajectories.

For every state it computes the weighted log-density of each mixture component
(``log w_k + log N(s | μ_k, Σ_k)`` from the precision Cholesky factors, as sklearn's
``_estimate_weighted_log_prob`` does), keeps the most responsible component (the first
on ties, like ``numpy.argmax``) and the log-sum-exp over components, and accumulates
both per trajectory. Nothing of size ``(states, K)`` is ever materialised, and
trajectories are processed in parallel. Components whose weighted density is below
``exp(-40)`` times the best one's are left out of the log-sum-exp: they cannot change
it by more than ~1e-16 relative.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# exp(-40) < 4.3e-18: K such terms added to the leading 1 cannot move the sum by
# more than ~1e-16 relative, so they are skipped (most components are that far).
_NEGLIGIBLE = -40.0


@numba.njit(parallel=True, cache=True, nogil=True, fastmath={"contract"})
def _assign_kernel(
    states: np.ndarray,
    offsets: np.ndarray,
    precision_cholesky: np.ndarray,
    projected_means: np.ndarray,
    constant: np.ndarray,
    counts: np.ndarray,
    log_likelihood: np.ndarray,
) -> None:  # pragma: no cover - compiled
    # precision_cholesky is (d, d, K) and projected_means (d, K): the innermost loops
    # run over the K components, contiguously, so that they vectorise.
    dim, n_components = projected_means.shape
    for i in numba.prange(offsets.shape[0] - 1):
        projected = np.empty(n_components)
        weighted = np.empty(n_components)
        total = 0.0
        for t in range(offsets[i], offsets[i + 1]):
            weighted[:] = 0.0
            for e in range(dim):
                for k in range(n_components):
                    projected[k] = -projected_means[e, k]
                for j in range(e + 1):  # sklearn's precision Cholesky is upper
                    x = states[t, j]
                    for k in range(n_components):
                        projected[k] += x * precision_cholesky[j, e, k]
                for k in range(n_components):
                    weighted[k] += projected[k] * projected[k]
            best = -np.inf
            best_k = 0
            for k in range(n_components):
                value = constant[k] - 0.5 * weighted[k]
                weighted[k] = value
                if value > best:
                    best = value
                    best_k = k
            acc = 0.0
            for k in range(n_components):
                gap = weighted[k] - best
                if gap > _NEGLIGIBLE:
                    acc += math.exp(gap)
            total += best + math.log(acc)
            counts[i, best_k] += 1
        log_likelihood[i] = total / (offsets[i + 1] - offsets[i])


def assign_trajectories(
    states: np.ndarray,
    offsets: np.ndarray,
    precision_cholesky: np.ndarray,
    projected_means: np.ndarray,
    constant: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Component counts and average log-density of every trajectory.

    Args:
        states: ``(total_states, d)`` all states, trajectory ``i`` being
            ``states[offsets[i]:offsets[i+1]]`` (each non-empty).
        offsets: ``(n + 1,)`` trajectory boundaries.
        precision_cholesky: ``(K, d, d)`` precision Cholesky factors (upper
            triangular, as sklearn stores them).
        projected_means: ``(K, d)`` means multiplied by their precision Cholesky.
        constant: ``(K,)`` ``log w_k + log det(P_k) - d/2 log(2π)``.

    Returns:
        ``(counts, log_likelihood)`` of shapes ``(n, K)`` (int64) and ``(n,)``.
    """
    n = len(offsets) - 1
    counts = np.zeros((n, len(constant)), dtype=np.int64)
    log_likelihood = np.empty(n)
    _assign_kernel(
        np.ascontiguousarray(states, dtype=np.float64),
        np.ascontiguousarray(offsets, dtype=np.int64),
        np.ascontiguousarray(np.transpose(precision_cholesky, (1, 2, 0)), np.float64),
        np.ascontiguousarray(np.transpose(projected_means), dtype=np.float64),
        np.ascontiguousarray(constant, dtype=np.float64),
        counts,
        log_likelihood,
    )
    return counts, log_likelihood
