"""Fused numba kernel scoring a batch of 2-D paths against circular obstacles."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(parallel=True, cache=True, nogil=True)
def _score_kernel(
    paths: np.ndarray,
    obstacles: np.ndarray,
    workspace: np.ndarray,
    length: np.ndarray,
    hits: np.ndarray,
    bad: np.ndarray,
) -> None:  # pragma: no cover - compiled
    n, n_states, _ = paths.shape
    x_low, x_high = workspace[0, 0], workspace[0, 1]
    y_low, y_high = workspace[1, 0], workspace[1, 1]
    for i in numba.prange(n):
        total = 0.0
        n_hits = 0
        n_bad = 0
        for t in range(n_states - 1):
            ax, ay = paths[i, t, 0], paths[i, t, 1]
            bx, by = paths[i, t + 1, 0], paths[i, t + 1, 1]
            dx, dy = bx - ax, by - ay
            squared = dx * dx + dy * dy
            total += math.sqrt(squared)
            squared = max(squared, 1e-300)
            hit = False
            for o in range(obstacles.shape[0]):
                cx, cy, radius = obstacles[o, 0], obstacles[o, 1], obstacles[o, 2]
                u = ((cx - ax) * dx + (cy - ay) * dy) / squared
                u = min(max(u, 0.0), 1.0)
                px, py = ax + u * dx - cx, ay + u * dy - cy
                if px * px + py * py < radius * radius:
                    hit = True
            outside = (
                ax < x_low
                or ax > x_high
                or ay < y_low
                or ay > y_high
                or bx < x_low
                or bx > x_high
                or by < y_low
                or by > y_high
            )
            n_hits += hit
            n_bad += hit or outside
        length[i] = total
        hits[i] = n_hits
        bad[i] = n_bad


def score_paths(
    paths: np.ndarray, obstacles: np.ndarray, workspace: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Length and faults of every path.

    Args:
        paths: ``(n, T, 2)`` states.
        obstacles: ``(n_obstacles, 3)`` circles ``(centre_x, centre_y, radius)``.
        workspace: ``((x_low, x_high), (y_low, y_high))``.

    Returns:
        ``(length, hits, bad)``, each ``(n,)``: path length, number of segments that
        touch an obstacle, and number of segments that touch an obstacle or have an
        end outside the workspace.
    """
    n = len(paths)
    length = np.empty(n)
    hits = np.empty(n, dtype=np.int64)
    bad = np.empty(n, dtype=np.int64)
    _score_kernel(
        np.ascontiguousarray(paths, dtype=np.float64),
        np.ascontiguousarray(obstacles, dtype=np.float64),
        np.ascontiguousarray(workspace, dtype=np.float64),
        length,
        hits,
        bad,
    )
    return length, hits, bad
