"""The in-process evaluator: the environment's own vectorised ``evaluate``."""

from __future__ import annotations

import abc

import numpy as np

from lfbd.envs import EnvironmentSpec, Rollouts

__all__ = ["Evaluator", "LocalEvaluator"]


class Evaluator(abc.ABC):
    """Evaluates batches of policy parameters; usable as a context manager."""

    @abc.abstractmethod
    def evaluate(self, params: np.ndarray) -> Rollouts:
        """Rolls out ``(n, param_dim)`` policies and returns ``n`` rollouts in order."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Releases workers; the default holds none."""

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalEvaluator(Evaluator):
    """Builds the environment from its spec once and evaluates in this process.

    Args:
        spec: The environment spec (name + kwargs).
    """

    def __init__(self, spec: EnvironmentSpec) -> None:
        self.spec = spec
        self.environment = spec.make()

    def evaluate(self, params: np.ndarray) -> Rollouts:
        return self.environment.evaluate(params)
