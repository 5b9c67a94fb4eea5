"""How well an archive covers the demonstrations, and what it holds beyond them.

- **Demonstration coverage:** for each demonstration, the distance to the nearest
  valid elite's trajectory (mean point-wise Euclidean distance after resampling both
  to a common length) and to the valid elite whose code is closest (the search of
  Alg. 3); mean and max over demonstrations. And whether "likely" means "like the
  demonstrations": the likeliest tenth's mean distance to their nearest
  demonstration, against the median valid elite's.
- **Modes:** with an environment that labels modes (``Environment.modes``), valid
  elites per mode, and per mode among the most likely tenth (Fig. 1D in numbers).
- **Beyond the demonstrations:** valid elites less likely than the least likely
  demonstration (solutions the demonstrations did not show, Sec. 5).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from lfbd.trajectories import TrajectoryBatch, resample
from lfbd.views._run_like import RunLike
from lfbd.views.search import code_distances

#: Common length trajectories are resampled to before point-wise comparison.
RESAMPLE_LENGTH = 50


def demo_distances(demos: np.ndarray, resampled: np.ndarray) -> np.ndarray:
    """``(k, n)`` mean point-wise distances from ``(k, L, d)`` resampled demos to
    ``(n, L, d)`` resampled trajectories (one ``(L, d)`` demo gives ``(n,)``).

    One fused, parallel pass (numba) instead of a ``(n, L, d)`` difference array per
    demonstration.
    """
    demos = np.ascontiguousarray(demos, dtype=np.float64)
    single = demos.ndim == 2
    distances = _mean_distances(
        demos[None] if single else demos,
        np.ascontiguousarray(resampled, dtype=np.float64),
    )
    return distances[0] if single else distances


@numba.njit(parallel=True, cache=True)
def _mean_distances(demos: np.ndarray, trajectories: np.ndarray) -> np.ndarray:
    k, length, dim = demos.shape
    n = trajectories.shape[0]
    out = np.empty((k, n))
    for j in numba.prange(n):
        for i in range(k):
            total = 0.0
            for t in range(length):
                squared = 0.0
                for c in range(dim):
                    diff = trajectories[j, t, c] - demos[i, t, c]
                    squared += diff * diff
                total += np.sqrt(squared)
            out[i, j] = total / length
    return out


def _mode_counts(labels: np.ndarray | None) -> dict[str, int] | None:
    if labels is None:
        return None
    names, counts = np.unique(np.asarray(labels, dtype=str), return_counts=True)
    return {str(k): int(v) for k, v in zip(names, counts, strict=True)}


def analyse(run: RunLike, *, top_fraction: float = 0.1) -> dict[str, Any]:
    """Coverage, mode and beyond-the-demonstrations figures of a run's archive.

    Valid elites are re-simulated once to get their trajectories.

    Returns:
        A JSON-ready dict (see the module docstring), also stored under
        ``"analysis"`` in every run's ``summary.json``.
    """
    env, encoder = run.environment, run.encoder
    demos = run.demos if run.demos is not None else env.demos()
    data = run.archive.data(["solution", "measures", "valid", "log_likelihood"])
    valid = data["valid"].astype(bool)
    demo_log_likelihood = encoder.log_likelihood(demos)
    result: dict[str, Any] = {
        "valid_elites": int(valid.sum()),
        "demo_log_likelihood_min": float(demo_log_likelihood.min()),
        "beyond_demonstrations": int(
            np.sum(data["log_likelihood"][valid] < demo_log_likelihood.min())
        ),
    }
    if not valid.any():
        result.update(coverage=None, modes=None)
        return result

    elites: TrajectoryBatch = run.valid_trajectories()
    resampled = resample(elites)
    demo_codes = encoder.encode(demos)
    valid_codes = data["measures"][valid]
    nearest, matched = [], []
    all_distances = demo_distances(resample(demos), resampled)  # (k, n)
    for distances, code in zip(all_distances, demo_codes, strict=True):
        nearest.append(float(distances.min()))
        by_code = code_distances(run, valid_codes, code)
        matched.append(float(distances[np.argmin(by_code)]))
    likelihood = data["log_likelihood"][valid]
    top = likelihood >= np.quantile(likelihood, 1 - top_fraction)
    to_nearest_demo = all_distances.min(axis=0)  # (n,) each elite's nearest demo
    result["coverage"] = {
        "nearest_valid_mean": float(np.mean(nearest)),
        "nearest_valid_max": float(np.max(nearest)),
        "closest_code_mean": float(np.mean(matched)),
        "closest_code_max": float(np.max(matched)),
        "per_demo_nearest_valid": nearest,
        "per_demo_closest_code": matched,
        # Does the likelihood mean "like the demonstrations"? The likeliest elites'
        # distance to their nearest demonstration against the median elite's.
        "likeliest_nearest_demo_mean": float(np.mean(to_nearest_demo[top])),
        "valid_nearest_demo_median": float(np.median(to_nearest_demo)),
    }

    labels = env.modes(elites)
    if labels is None:
        result["modes"] = None
        return result
    result["modes"] = {
        "demonstrations": _mode_counts(env.modes(demos)),
        "valid_elites": _mode_counts(labels),
        f"valid_elites_top_{round(100 * top_fraction)}pct_likelihood": _mode_counts(
            labels[top]
        ),
    }
    return result
