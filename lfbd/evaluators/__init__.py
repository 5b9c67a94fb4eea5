"""Evaluators: where rollouts run.

.. autosummary::

    Evaluator
    LocalEvaluator
    RayEvaluator
    EvaluationError
    rollout_seeds
"""

from lfbd.evaluators._base import Evaluator, rollout_seeds
from lfbd.evaluators._local import LocalEvaluator
from lfbd.evaluators._ray import EvaluationError, RayEvaluator

__all__ = [
    "EvaluationError",
    "Evaluator",
    "LocalEvaluator",
    "RayEvaluator",
    "rollout_seeds",
]
