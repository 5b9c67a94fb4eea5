"""The callback interface: what a run tells the code that watches it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lfbd._loop import METRIC_COLUMNS, Components, RunState
from lfbd._run import Run


@dataclass
class RunContext:
    """What a callback sees of a run.

    Attributes:
        components: The built parts (config, environment, demos, encoder, evaluator).
        state: The changing state (archive, scheduler, counters, metrics rows).
        path: The run folder, or None for a run kept in memory.
        stop_requested: Set by a callback to end the search after this iteration
            (the state stays consistent; the run is then checkpointed and
            reported as interrupted).
        interrupted: At ``on_run_end``: whether the search stopped before its
            budget was spent.
        extra: Scratch space callbacks may share.
    """

    components: Components
    state: RunState
    path: Path | None
    stop_requested: bool = False
    interrupted: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    def as_run(self) -> Run:
        """The run as it stands: a [`Run`][lfbd.Run] of the archive, metrics and
        summary so far (what ``lfbd run`` returns once the search ends)."""
        import pandas as pd

        return Run(
            config=self.components.config,
            environment=self.components.environment,
            encoder=self.components.encoder,
            archive=self.state.archive,
            metrics=pd.DataFrame(self.state.rows, columns=METRIC_COLUMNS),
            summary=self.state.summary(self.components),
            path=self.path,
            demos=self.components.demos,
            elite_states=self.state.elite_states,
        )


class Callback:
    """Hooks called by the run loop; override the ones you need.

    A callback is a plugin of the group ``lfbd.callbacks``, built from its config
    section (``callbacks: [{name: ..., **kwargs}]``) like any plugin, so its
    constructor takes only its own keyword arguments; the run is handed to the
    hooks. Hooks run in the order the callbacks are listed, built-ins first.
    """

    def on_run_start(self, run: RunContext) -> None:
        """Before the first iteration of this session (also after a resume)."""

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        """After each iteration; ``record`` is its metrics row (``metrics.csv``)."""

    def on_run_end(self, run: RunContext) -> None:
        """After the last iteration, or when the search was stopped
        (``run.interrupted``); before the run's outputs are written."""
