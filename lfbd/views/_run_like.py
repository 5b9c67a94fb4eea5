"""What a view needs of a run: the `RunLike` protocol, and re-simulating elites.

The views (analysis, post-hoc search, plots, archive views, the report, the exports,
the notebook display) read a run through this protocol. [`Run`][lfbd.Run] satisfies
it; it stands above the views and its methods call down into them, so that no view
imports `Run` back.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    import pandas as pd
    from ribs.archives import ArchiveBase

    from lfbd.config import ExperimentConfig
    from lfbd.encoders import Encoder
    from lfbd.envs import Environment, Rollouts
    from lfbd.evaluators import Evaluator
    from lfbd.trajectories import TrajectoryBatch


class RunLike(Protocol):
    """A finished (or loaded) run as the views read it; see [`Run`][lfbd.Run] for
    what each attribute holds."""

    config: ExperimentConfig
    environment: Environment
    encoder: Encoder
    archive: ArchiveBase
    metrics: pd.DataFrame
    summary: dict[str, Any]
    path: Path | None
    demos: Any
    evaluator: Evaluator | None

    def valid_trajectories(self) -> TrajectoryBatch:
        """States of every valid elite, in the order of ``archive.data()``."""
        ...


def resimulate(
    environment: Environment, solutions: np.ndarray, seeds: np.ndarray | None
) -> Rollouts:
    """Rolls out ``(n, param_dim)`` elites again with their ``(n,)`` rollout seeds
    (None for archives from before elites kept them: unseeded)."""
    if seeds is not None:
        seeds = np.asarray(seeds, dtype=np.uint64)
    return environment.evaluate(solutions, seeds)
