"""Human-like demonstrations for the Franka scene.

The paper recorded 140 demonstrations with a motion tracker (not public), 240 to 726
states each. These stand in for them: pointer paths from the start to the goal
around the cube, alternately on its far and near side, each

- a smooth curve through the start, a point beside the cube (at a random clearance)
  and the goal, bent a little at random;
- timed like a human reaching movement: two minimum-jerk strokes (start to beside
  the cube, then to the goal) with a random pause between them and random stroke
  durations, so that lengths spread over 240 to 726 states;
- with a small tremor (0.5 mm, smoothed);

and each checked valid: the arm follows it without touching the cube or the table.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from scipy.interpolate import CubicSpline

from lfbd.trajectories import TrajectoryBatch

__all__ = ["human_like_demos"]


class _Scene(Protocol):
    """What the demonstrations need of the arm's environment: the table's layout
    (``(2,)`` arrays, metres) and the validity of a batch of pointer paths."""

    cube_half_extents: np.ndarray
    cube_center: np.ndarray
    start: np.ndarray
    goal: np.ndarray

    def validate_states(self, batch: TrajectoryBatch) -> np.ndarray: ...


MIN_LENGTH, MAX_LENGTH = 240, 726


def _minimum_jerk(n: int) -> np.ndarray:
    """``(n,)`` progress from 0 to 1 with the minimum-jerk profile."""
    tau = np.linspace(0.0, 1.0, n)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def _one(env: _Scene, side: int, rng: np.random.Generator) -> np.ndarray:
    hx = env.cube_half_extents[0]
    clearance = rng.uniform(0.12, 0.2)
    beside = env.cube_center + np.array([side * (hx + clearance), rng.normal(0, 0.02)])
    # The geometric path: a spline through start, beside and goal, with two
    # bends drawn at random between them.
    bend_a = (env.start + beside) / 2 + rng.normal(0, 0.015, 2) + [side * 0.05, 0]
    bend_b = (beside + env.goal) / 2 + rng.normal(0, 0.015, 2) + [side * 0.05, 0]
    knots = np.array([env.start, bend_a, beside, bend_b, env.goal])
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
    curve = CubicSpline(s / s[-1], knots, bc_type="natural")
    # The timing: two minimum-jerk strokes with a pause between them.
    total = int(rng.integers(MIN_LENGTH, MAX_LENGTH + 1))
    pause = int(rng.integers(0, total // 5))
    first = int(rng.uniform(0.35, 0.65) * (total - pause))
    second = total - pause - first
    middle = s[2] / s[-1]
    progress = np.concatenate(
        [
            middle * _minimum_jerk(first),
            np.full(pause, middle),
            middle + (1 - middle) * _minimum_jerk(second),
        ]
    )
    path = curve(progress)
    tremor = rng.normal(0, 0.0005, path.shape)
    kernel = np.ones(9) / 9
    tremor = np.stack([np.convolve(tremor[:, k], kernel, "same") for k in range(2)], 1)
    tremor[[0, -1]] = 0.0
    return path + tremor


def human_like_demos(env: _Scene, n: int, seed: int) -> TrajectoryBatch:
    """``n`` valid demonstrations, alternately far and near side, seeded."""
    rng = np.random.default_rng(seed)
    demos: list[np.ndarray] = []
    attempts = 0
    while len(demos) < n:
        attempts += 1
        if attempts > 20 * n:
            raise RuntimeError(
                "Could not draw valid Franka demonstrations for this scene; move the "
                "cube or widen the workspace."
            )
        side = 1 if len(demos) % 2 == 0 else -1
        path = _one(env, side, rng)
        if env.validate_states(TrajectoryBatch.from_list([path]))[0]:
            demos.append(path)
    return TrajectoryBatch.from_list(demos)
