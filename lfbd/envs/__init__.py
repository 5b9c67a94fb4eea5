"""Environments: batch-first simulators of parameterised policies.

.. autosummary::

    Environment
    Rollouts
    PlanningEnvironment
    SecondObstaclePlanningEnvironment
    make
"""

from lfbd.envs._base import Environment, Rollouts
from lfbd.envs._planning import PlanningEnvironment, SecondObstaclePlanningEnvironment
from lfbd.envs._registry import EnvironmentSpec, make

__all__ = [
    "Environment",
    "EnvironmentSpec",
    "PlanningEnvironment",
    "Rollouts",
    "SecondObstaclePlanningEnvironment",
    "make",
]
