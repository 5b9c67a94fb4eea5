"""Every random stream of a run, derived from its one master seed.

- [`component_seeds()`][lfbd.utils._seeding.component_seeds]: independent seeds for
  the run's components (initial samples, archive, each emitter), split with
  `numpy.random.SeedSequence`;
- [`rollout_seeds()`][lfbd.utils.rollout_seeds]: one seed per rollout, from the run
  seed and the rollout's position in the run only, so a stochastic environment gives the
  same result wherever (on which worker, in which chunk) the rollout runs.
"""

from __future__ import annotations

import numpy as np


def component_seeds(seed: int, n: int) -> list[int]:
    """``n`` independent 32-bit seeds derived from the run's master seed."""
    children = np.random.SeedSequence(seed).spawn(n)
    return [int(child.generate_state(1)[0]) for child in children]


def rollout_seeds(run_seed: int, start: int, n: int) -> np.ndarray:
    """``(n,)`` uint64 seeds of rollouts ``start .. start + n - 1`` of a run: the run
    seed in the high 32 bits, the rollout's position in the low 32 bits."""
    base = np.uint64(run_seed % 2**32) << np.uint64(32)
    return base + np.arange(start, start + n, dtype=np.uint64)
