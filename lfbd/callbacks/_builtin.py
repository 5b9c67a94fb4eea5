"""Built-in callbacks: progress bar, metrics file, checkpoints, Ctrl-C handling."""

from __future__ import annotations

import signal
import threading
import time
from typing import Any

import pandas as pd
from tqdm.auto import tqdm

from lfbd._loop import METRIC_COLUMNS
from lfbd.callbacks._base import Callback, RunContext
from lfbd.store._checkpoints import write_checkpoint
from lfbd.store._layout import RunLayout
from lfbd.utils._atomic import atomic_path


class ProgressBar(Callback):
    """A tqdm bar over the evaluation budget, with archive size and valid elites."""

    def __init__(self, *, leave: bool = True) -> None:
        self.leave = leave
        self._bar: Any = None

    def on_run_start(self, run: RunContext) -> None:
        config = run.components.config
        self._bar = tqdm(
            total=config.evaluations,
            initial=run.state.evaluations,
            unit="eval",
            dynamic_ncols=True,
            desc=config.name,
            leave=self.leave,
        )

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        self._bar.update(record["evaluations"] - self._bar.n)
        self._bar.set_postfix(
            archive=record["archive_size"], valid=record["valid_elites"], refresh=False
        )

    def on_run_end(self, run: RunContext) -> None:
        if self._bar is not None:
            self._bar.close()


class MetricsCSV(Callback):
    """Writes ``metrics.csv`` (one row per iteration) into the run folder when the
    search ends, and every ``every_iterations`` iterations if set."""

    def __init__(self, *, every_iterations: int | None = None) -> None:
        if every_iterations is not None and every_iterations < 1:
            raise ValueError(
                f"every_iterations must be at least 1, got {every_iterations}."
            )
        self.every_iterations = every_iterations

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        every = self.every_iterations
        if every and (record["iteration"] + 1) % every == 0:
            self._write(run)

    def on_run_end(self, run: RunContext) -> None:
        self._write(run)

    @staticmethod
    def _write(run: RunContext) -> None:
        if run.path is None:
            return
        frame = pd.DataFrame(run.state.rows, columns=METRIC_COLUMNS)
        with atomic_path(RunLayout(run.path).metrics) as tmp:
            frame.to_csv(tmp, index=False)


class Checkpointer(Callback):
    """Writes resumable checkpoints (`lfbd.store._checkpoints`) after every
    ``every_iterations`` iterations and/or every ``every_seconds``, and one when the
    search is stopped early; keeps the newest ``keep``."""

    def __init__(
        self,
        *,
        every_iterations: int | None = None,
        every_seconds: float | None = None,
        keep: int = 2,
    ) -> None:
        self.every_iterations = every_iterations
        self.every_seconds = every_seconds
        self.keep = keep
        self._last = time.perf_counter()

    def on_run_start(self, run: RunContext) -> None:
        self._last = time.perf_counter()

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        if run.path is None or run.state.done(run.components.config):
            return  # the finished run writes its outputs instead
        if self.due(len(run.state.rows), time.perf_counter() - self._last):
            self.write(run)

    def due(self, iteration: int, seconds_since: float) -> bool:
        """Whether the schedule asks for a checkpoint after ``iteration`` batches,
        ``seconds_since`` after the last one."""
        every, seconds = self.every_iterations, self.every_seconds
        by_count = every is not None and every > 0 and iteration % every == 0
        by_time = seconds is not None and seconds_since >= seconds
        return by_count or by_time

    def on_run_end(self, run: RunContext) -> None:
        if run.interrupted and run.path is not None:
            self.write(run)

    def write(self, run: RunContext) -> None:
        """Writes one checkpoint of the run's current state."""
        state, components = run.state, run.components
        saved = {
            "format_version": 2,
            "config": components.config.to_dict(),
            "state": _snapshot(state, components),
            "encoder": components.encoder,
        }
        assert run.path is not None  # callers check: only runs with a folder
        write_checkpoint(
            RunLayout(run.path).checkpoints,
            len(state.rows),
            saved,
            identity=components.config.identity,
            keep=self.keep,
        )
        self._last = time.perf_counter()


def _snapshot(state, components):
    """The state with its clock folded to elapsed totals (what a resume continues)."""
    from dataclasses import replace

    return replace(state, clock=state.clock.saved(components.evaluator))


class InterruptHandler(Callback):
    """Ctrl-C, and SIGTERM alike (what a cluster's scheduler or ``kill`` sends): the
    first signal sets `requested` (as a callback: asks the loop to stop after the
    batch in flight; the run is then checkpointed and its outputs written) and
    `signum`; a second one raises ``KeyboardInterrupt`` at once. Only in the main
    thread. Also a context manager, for work that must not be cut (writing files).
    """

    #: The signals handled.
    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self._previous: dict[int, Any] = {}
        self.requested = False
        self.signum: int | None = None

    def install(self) -> None:
        """Takes over SIGINT and SIGTERM (until
        [`restore()`][lfbd.callbacks.InterruptHandler.restore])."""
        if threading.current_thread() is not threading.main_thread():
            return

        def handler(signum, frame):
            if self.requested:
                raise KeyboardInterrupt
            self.requested = True
            self.signum = signum

        for number in self.SIGNALS:
            self._previous[number] = signal.signal(number, handler)

    def restore(self) -> None:
        """Gives the signals back to their previous handlers."""
        for number, previous in self._previous.items():
            signal.signal(number, previous)
        self._previous = {}

    def __enter__(self) -> InterruptHandler:
        self.install()
        return self

    def __exit__(self, *exc: object) -> None:
        self.restore()

    def on_run_start(self, run: RunContext) -> None:
        self.install()

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        if self.requested:
            run.stop_requested = True

    def on_run_end(self, run: RunContext) -> None:
        self.restore()
