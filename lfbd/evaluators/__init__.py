"""Evaluators: where rollouts run.

.. autosummary::

    Evaluator
    LocalEvaluator
    RayEvaluator
    EvaluationError
    connect_ray
    init_local_ray
    rollout_seeds
"""

from lfbd.evaluators._base import EvaluationError, Evaluator, rollout_seeds
from lfbd.evaluators._local import LocalEvaluator
from lfbd.evaluators._ray import RayEvaluator, connect_ray, init_local_ray

__all__ = [
    "EvaluationError",
    "Evaluator",
    "LocalEvaluator",
    "RayEvaluator",
    "connect_ray",
    "init_local_ray",
    "rollout_seeds",
]
