"""The evaluator interface: where a batch of rollouts runs."""

from __future__ import annotations

import abc

import numpy as np

from lfbd.envs import Rollouts
from lfbd.errors import LfbdError


class EvaluationError(LfbdError, RuntimeError):
    """A batch of rollouts could not be evaluated; the message names the part of the
    batch and why."""


class Evaluator(abc.ABC):
    """Evaluates batches of policy parameters; usable as a context manager.

    An evaluator is built from the environment spec plus the keyword arguments of
    the config's ``evaluator`` section, and owns whatever runs the rollouts.

    Attributes:
        workers: Number of processes rolling out in parallel.
    """

    workers: int = 1

    @abc.abstractmethod
    def evaluate(self, params: np.ndarray, seeds: np.ndarray) -> Rollouts:
        """Rolls out ``(n, param_dim)`` policies with ``(n,)`` seeds, in order."""

    @property
    def worker_cpu_time_s(self) -> float:
        """CPU seconds spent in worker processes (0 when rollouts run in-process)."""
        return 0.0

    def close(self) -> None:  # noqa: B027 - optional hook
        """Releases workers; the default holds none. A second call does nothing
        (a run closes its evaluator before its constraint checks, and again at its
        end)."""

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
