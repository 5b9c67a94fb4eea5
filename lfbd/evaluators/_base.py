"""The evaluator interface: where a batch of rollouts runs."""

from __future__ import annotations

import abc

import numpy as np

from lfbd.envs import Rollouts

__all__ = ["Evaluator", "rollout_seeds"]


def rollout_seeds(run_seed: int, start: int, n: int) -> np.ndarray:
    """``(n,)`` uint64 seeds of rollouts ``start .. start + n - 1`` of a run.

    A rollout's seed depends on the run seed and on its position in the run only, so
    a stochastic environment gives the same result wherever the rollout runs.
    """
    base = np.uint64(run_seed % 2**32) << np.uint64(32)
    return base + np.arange(start, start + n, dtype=np.uint64)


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
        """Releases workers; the default holds none."""

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
