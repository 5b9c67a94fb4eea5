"""TensorBoard logging of a run (tensorboardX)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lfbd.callbacks._base import Callback, RunContext
from lfbd.layout import RunLayout

__all__ = ["TensorBoardLogger"]


class TensorBoardLogger(Callback):
    """Logs each iteration's archive size, valid elites, QD score, coverage and best
    reward (x axis: evaluations), and at the end the trajectory figure as an image.

    Args:
        log_dir: Where the event files go; default ``RUN/tensorboard`` (or
            ``runs/tensorboard/<name>`` for a run kept in memory).
        figure: Log the final trajectory figure (re-simulates the valid elites).
    """

    def __init__(self, *, log_dir: str | None = None, figure: bool = True) -> None:
        self.log_dir = log_dir
        self.figure = figure
        self._writer: Any = None

    def on_run_start(self, run: RunContext) -> None:
        from tensorboardX import SummaryWriter

        if self.log_dir is not None:
            folder = Path(self.log_dir)
        elif run.path is not None:
            folder = RunLayout(run.path).tensorboard
        else:
            folder = RunLayout(Path("runs")).tensorboard / run.components.config.name
        self._writer = SummaryWriter(logdir=str(folder))

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        step = record["evaluations"]
        for key in ("archive_size", "valid_elites", "qd_score", "best_reward"):
            self._writer.add_scalar(f"archive/{key}", record[key], step)
        self._writer.add_scalar(
            "archive/coverage", float(run.state.archive.stats.coverage), step
        )

    def on_run_end(self, run: RunContext) -> None:
        if self._writer is None:
            return
        if self.figure and not run.interrupted and len(run.state.archive):
            from lfbd.plots import trajectory_figure

            self._writer.add_figure(
                "trajectories", trajectory_figure(run.as_run()), run.state.evaluations
            )
        self._writer.close()
        self._writer = None
