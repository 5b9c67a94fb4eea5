"""TensorBoard logging of a run (tensorboardX)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lfbd.atomic import make_folder
from lfbd.callbacks._base import Callback, RunContext
from lfbd.layout import RunLayout

__all__ = ["TensorBoardLogger"]


class TensorBoardLogger(Callback):
    """Logs each iteration's archive size, valid elites, QD score, coverage and best
    reward (x axis: evaluations), and at the end the trajectory figure as an image.

    Args:
        log_dir: Where the event files go, a relative path inside the run folder
            (inside the current folder for a run kept in memory); default
            ``RUN/tensorboard`` (or ``runs/tensorboard/<name>`` in memory). A config
            is shared: an absolute path or ``..`` is refused, so that it cannot make
            lfbd write elsewhere.
        figure: Log the final trajectory figure (re-simulates the valid elites).

    Raises:
        ValueError: ``log_dir`` is absolute or leaves the folder.
    """

    def __init__(self, *, log_dir: str | None = None, figure: bool = True) -> None:
        if log_dir is not None:
            parts = Path(log_dir).parts
            if Path(log_dir).is_absolute() or ".." in parts or not parts:
                raise ValueError(
                    f"TensorBoardLogger.log_dir = {log_dir!r}: give a relative path "
                    "inside the run folder (no leading '/', no '..')."
                )
        self.log_dir = log_dir
        self.figure = figure
        self._writer: Any = None

    def on_run_start(self, run: RunContext) -> None:
        from tensorboardX import SummaryWriter

        if self.log_dir is not None:
            folder = (run.path or Path()) / self.log_dir
        elif run.path is not None:
            folder = RunLayout(run.path).tensorboard
        else:
            folder = RunLayout(Path("runs")).tensorboard / run.components.config.name
        self._writer = SummaryWriter(logdir=str(make_folder(folder)))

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
