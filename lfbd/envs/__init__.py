"""Environments: batch-first simulators of parameterised policies.

.. autosummary::

    Environment
    NoDemonstrationsError
    Rollouts
    PlanningEnvironment
    SecondObstaclePlanningEnvironment
    GymnasiumEnvironment
    BatchedMLP
    make

``GymnasiumEnvironment`` (and ``MaskedSyncVectorEnv``) import gymnasium, so they are
loaded on first access only.
"""

from typing import Any

from lfbd.envs._base import Environment, NoDemonstrationsError, Rollouts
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
    "clamped_bspline_basis",
    "make",
]


def __getattr__(name: str) -> Any:
    if name in ("GymnasiumEnvironment", "MaskedSyncVectorEnv"):
        from lfbd.envs import _gymnasium

        return getattr(_gymnasium, name)
    raise AttributeError(f"module 'lfbd.envs' has no attribute {name!r}")
