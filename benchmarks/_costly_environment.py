"""Planning environments whose every rollout costs a fixed amount of time.

- `CostlyPlanningEnvironment` spins the CPU (a slow simulator, one highway-env
  episode is 5-10 ms), for the Ray benchmark on this machine's cores.
- `SleepingPlanningEnvironment` waits without using the CPU, so that many logical
  workers can be busy on few cores: the scale-out benchmark measures lfbd's own
  overhead with it, not the machine's cores.

Ray workers import them as ``_costly_environment:<class>`` with ``benchmarks/`` on
their ``PYTHONPATH``.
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


class SleepingPlanningEnvironment(PlanningEnvironment):
    """:class:`PlanningEnvironment` whose ``(n, 6)`` batch also waits ``n * sleep_ms``
    milliseconds in all (its own rollouts included), using no CPU while it waits."""

    def __init__(self, *, sleep_ms: float = 5.0, **kwargs) -> None:
        super().__init__(**kwargs)
        self.sleep_ms = sleep_ms

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        deadline = time.perf_counter() + len(params) * self.sleep_ms / 1000
        rollouts = super().evaluate(params, seeds)
        time.sleep(max(0.0, deadline - time.perf_counter()))
        return rollouts
