"""Evaluators: where rollouts run.

.. autosummary::

    Evaluator
    LocalEvaluator
"""

from lfbd.evaluators._local import Evaluator, LocalEvaluator

__all__ = ["Evaluator", "LocalEvaluator"]
