"""A planning environment whose every rollout costs a fixed amount of CPU time.

Stands in for a slow simulator (one highway-env episode is 5-10 ms) in the Ray
benchmark; Ray workers import it as ``_costly_environment:CostlyPlanningEnvironment``
with ``benchmarks/`` on their ``PYTHONPATH``.
"""

from __future__ import annotations

import time

import numpy as np

from lfbd.envs import PlanningEnvironment, Rollouts


class CostlyPlanningEnvironment(PlanningEnvironment):
    """:class:`PlanningEnvironment` that also spins the CPU ``cost_ms`` per rollout."""

    def __init__(self, *, cost_ms: float = 7.0, **kwargs) -> None:
        super().__init__(**kwargs)
        self.cost_ms = cost_ms

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        deadline = time.process_time() + len(params) * self.cost_ms / 1000
        while time.process_time() < deadline:
            pass
        return super().evaluate(params, seeds)
