"""Environments: batch-first simulators of parameterised policies.

- [`Environment`][lfbd.envs.Environment]: A simulator that rolls out a batch of
  parameterised policies at once.
- [`NoDemonstrationsError`][lfbd.envs.NoDemonstrationsError]: The environment ships no
  demonstrations; the config must give its own with ``demos: {path: ...}``.
- [`Rollouts`][lfbd.envs.Rollouts]: The outcome of evaluating a batch of ``n`` policy
  parameter vectors.
- [`PlanningEnvironment`][lfbd.envs.PlanningEnvironment]: 2-D path planning from
  ``start`` to ``goal`` around circular obstacles.
- [`SecondObstaclePlanningEnvironment`][lfbd.envs.SecondObstaclePlanningEnvironment]:
  `PlanningEnvironment` with a second obstacle (post-hoc constraint search).
- `GymnasiumEnvironment`: A gymnasium environment as
  an lfbd environment: ``n`` policies, ``n`` episodes.
- [`BatchedMLP`][lfbd.envs.BatchedMLP]: A ``tanh`` multi-layer perceptron whose weights
  are a flat parameter vector.
- [`make`][lfbd.envs.make]: Builds the environment registered as ``name`` (like
  ``gymnasium.make``).

``GymnasiumEnvironment`` (and ``MaskedSyncVectorEnv``) import gymnasium, so they are
loaded on first access only.
"""

from typing import Any

from lfbd.envs._base import Environment, NoDemonstrationsError, Rollouts, Transitions
from lfbd.envs._planning import (
    PlanningEnvironment,
    SecondObstaclePlanningEnvironment,
    clamped_bspline_basis,
)
from lfbd.envs._policies import BatchedMLP
from lfbd.envs._registry import EnvironmentSpec, make

__all__ = [
    "BatchedMLP",
    "Environment",
    "EnvironmentSpec",
    "GymnasiumEnvironment",
    "MaskedSyncVectorEnv",
    "NoDemonstrationsError",
    "PlanningEnvironment",
    "Rollouts",
    "SecondObstaclePlanningEnvironment",
    "Transitions",
    "clamped_bspline_basis",
    "make",
]


def __getattr__(name: str) -> Any:
    if name in ("GymnasiumEnvironment", "MaskedSyncVectorEnv"):
        from lfbd.envs import _gymnasium

        return getattr(_gymnasium, name)
    raise AttributeError(f"module 'lfbd.envs' has no attribute {name!r}")
