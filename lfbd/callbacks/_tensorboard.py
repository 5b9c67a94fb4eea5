"""TensorBoard logging of a run (tensorboardX)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lfbd.callbacks._base import Callback, RunContext
from lfbd.callbacks._trackers import (
    check_relative_folder,
    tracked_scalars,
    tracker_folder,
)
from lfbd.errors import MissingExtraError
from lfbd.store._layout import RunLayout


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
        MissingExtraError: tensorboardX is not installed.
        ValueError: ``log_dir`` is absolute or leaves the folder.
    """

    def __init__(self, *, log_dir: str | None = None, figure: bool = True) -> None:
        MissingExtraError.unless_installed(
            "tensorboardX", "TensorBoardLogger", "tensorboard"
        )
        check_relative_folder("TensorBoardLogger.log_dir", log_dir)
        self.log_dir = log_dir
        self.figure = figure
        self._writer: Any = None

    def on_run_start(self, run: RunContext) -> None:
        from tensorboardX import SummaryWriter

        if run.path is not None:
            default = RunLayout(run.path).tensorboard
        else:
            default = RunLayout(Path("runs")).tensorboard / run.components.config.name
        folder = tracker_folder(run, self.log_dir, default)
        self._writer = SummaryWriter(logdir=str(folder))

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        step = record["evaluations"]
        for key, value in tracked_scalars(run, record).items():
            self._writer.add_scalar(key, value, step)

    def on_run_end(self, run: RunContext) -> None:
        if self._writer is None:
            return
        if self.figure and not run.interrupted and len(run.state.archive):
            from lfbd.views._plots import trajectory_figure

            self._writer.add_figure(
                "trajectories", trajectory_figure(run.as_run()), run.state.evaluations
            )
        self._writer.close()
        self._writer = None
