"""Evaluators: where rollouts run.

- [`Evaluator`][lfbd.evaluators.Evaluator]: Evaluates batches of policy parameters;
  usable as a context manager.
- [`LocalEvaluator`][lfbd.evaluators.LocalEvaluator]: Builds the environment from its
  spec once and evaluates in this process.
- [`RayEvaluator`][lfbd.evaluators.RayEvaluator]: Evaluates batches on ``workers`` Ray
  actors.
- [`EvaluationError`][lfbd.evaluators.EvaluationError]: A batch of rollouts could not be
  evaluated; the message names the part of the batch and why.
- [`connect_ray`][lfbd.evaluators.connect_ray]: Connects this process to Ray unless it
  already is; returns whether it did (and so should shut Ray down when done).
- [`init_local_ray`][lfbd.evaluators.init_local_ray]: Starts a new local Ray instance,
  quietly, and returns the ``ray`` module.
- [`rollout_seeds`][lfbd.evaluators.rollout_seeds]: ``(n,)`` uint64 seeds of rollouts
  ``start .. start + n - 1`` of a run: the run seed in the high 32 bits, the rollout's
  position in the low 32 bits.
"""

from lfbd.evaluators._base import EvaluationError, Evaluator
from lfbd.evaluators._local import LocalEvaluator
from lfbd.evaluators._ray import RayEvaluator, connect_ray, init_local_ray
from lfbd.utils._seeding import rollout_seeds

__all__ = [
    "EvaluationError",
    "Evaluator",
    "LocalEvaluator",
    "RayEvaluator",
    "connect_ray",
    "init_local_ray",
    "rollout_seeds",
]
