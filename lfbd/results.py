"""A run's results in memory: [`Run`][lfbd.Run], the elite schema, re-simulation.

This module sits below the search loop and the run folder: the loop stores
`EXTRA_FIELDS` with every elite, the run folder writes and reads a `Run`, and the
analysis, plots, search and export take one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from ribs.archives import ArchiveBase

from lfbd.config import ExperimentConfig
from lfbd.encoders import Encoder
from lfbd.envs import Environment, Rollouts
from lfbd.trajectories import TrajectoryBatch

if TYPE_CHECKING:
    from lfbd.evaluators import Evaluator

__all__ = ["EXTRA_FIELDS", "Run", "resimulate"]

#: Fields every elite stores besides solution, objective and measures:
#: ``rollout_seed`` is the seed its rollout ran with, so that re-simulating an elite
#: of a stochastic environment gives back the trajectory that was encoded.
EXTRA_FIELDS: dict[str, tuple[tuple[int, ...], Any]] = {
    "valid": ((), np.bool_),
    "log_likelihood": ((), np.float64),
    "rollout_seed": ((), np.uint64),
}


def resimulate(
    environment: Environment, solutions: np.ndarray, seeds: np.ndarray | None
) -> Rollouts:
    """Rolls out ``(n, param_dim)`` elites again with their ``(n,)`` rollout seeds
    (None for archives from before elites kept them: unseeded)."""
    if seeds is not None:
        seeds = np.asarray(seeds, dtype=np.uint64)
    return environment.evaluate(solutions, seeds)


@dataclass
class Run:
    """A finished (or loaded) run.

    Attributes:
        config: The resolved experiment config.
        environment: The environment, rebuilt from the config's spec.
        encoder: The fitted encoder.
        archive: The ribs archive; elites carry ``valid`` and ``log_likelihood``.
        metrics: One row per iteration (see ``metrics.csv``).
        summary: The figures of ``summary.json``.
        path: The run folder, or None for a run kept in memory only.
        demos: The demonstrations the encoder was fitted on.
        evaluator: Where `valid_trajectories()` re-simulates: while a run's
            post-run steps run, the evaluator its search ran on (its Ray workers,
            say); otherwise None, this process.
    """

    config: ExperimentConfig
    environment: Environment
    encoder: Encoder
    archive: ArchiveBase
    metrics: pd.DataFrame
    summary: dict[str, Any]
    path: Path | None = None
    demos: Any = field(default=None, repr=False)
    evaluator: Evaluator | None = field(default=None, repr=False, compare=False)
    _valid_states: TrajectoryBatch | None = field(default=None, repr=False)

    def valid_trajectories(self) -> TrajectoryBatch:
        """States of every valid elite, in the order of ``archive.data()``.

        The elites are re-simulated on the first call and the result is kept, so the
        analysis and the plots of a run simulate them once.
        """
        if self._valid_states is None:
            data = self.archive.data()
            valid = data["valid"].astype(bool)
            seeds = data.get("rollout_seed")
            solutions = data["solution"][valid]
            if self.evaluator is not None and seeds is not None and valid.any():
                rollouts = self.evaluator.evaluate(
                    solutions, np.asarray(seeds[valid], dtype=np.uint64)
                )
            else:
                rollouts = resimulate(
                    self.environment, solutions, None if seeds is None else seeds[valid]
                )
            self._valid_states = rollouts.states
        return self._valid_states
