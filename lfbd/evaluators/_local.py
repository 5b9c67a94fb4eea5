"""The in-process evaluator: the environment's own vectorised ``evaluate``."""

from __future__ import annotations

import numpy as np

from lfbd.envs import EnvironmentSpec, Rollouts
from lfbd.evaluators._base import Evaluator


class LocalEvaluator(Evaluator):
    """Builds the environment from its spec once and evaluates in this process.

    Args:
        spec: The environment spec (name + kwargs).
    """

    def __init__(self, spec: EnvironmentSpec) -> None:
        self.spec = spec
        self.environment = spec.make()

    def evaluate(self, params: np.ndarray, seeds: np.ndarray) -> Rollouts:
        return self.environment.evaluate(params, seeds)
