"""Where a sweep's runs execute: strategies behind one interface.

An executor takes the unfinished ``(position, planned run)`` pairs of a sweep and
returns their results rows by position;
[`lfbd.ablation.run_sweep()`][lfbd.ablation.run_sweep] plans the sweep, hands the runs
to one executor and tabulates the rows, knowing nothing of how they ran. Three ship
with lfbd: [`Serial`][lfbd.sweep_executors.Serial] (one after another, in this
process), [`ProcessPool`][lfbd.sweep_executors.ProcessPool] (``parallel`` spawned
processes sharing the cores) and ``RayCluster`` (one Ray task per run,
`lfbd.cluster_sweep`). A new executor is a class with the same ``run`` method.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Protocol

from lfbd.sweep import PlannedRun, Sweep, limit_threads, log_row, resolve_and_execute

__all__ = ["ProcessPool", "Serial", "SweepExecutor", "executor_for"]


class SweepExecutor(Protocol):
    """Runs a sweep's unfinished runs; see the module docstring."""

    def run(
        self,
        sweep: Sweep,
        runs: Sequence[tuple[int, PlannedRun]],
        *,
        overrides: Sequence[str],
        allow_import_targets: bool,
        total: int,
        log: Callable[[str], None],
    ) -> dict[int, dict[str, Any]]:
        """Resolves and runs each ``(position, planned run)``; returns
        ``{position: results row}`` (a run that fails is a row, never an error).

        Args:
            sweep: The sweep the runs belong to.
            runs: The unfinished runs and their positions in the sweep.
            overrides: ``key=value`` overrides applied to every run.
            allow_import_targets: As for [`lfbd.sweep.resolve()`][lfbd.sweep.resolve].
            total: The sweep's number of runs (for the log).
            log: Called with one line per run.
        """
        ...


@dataclass(frozen=True)
class Serial:
    """One run after another, in this process."""

    def run(
        self,
        sweep: Sweep,
        runs: Sequence[tuple[int, PlannedRun]],
        *,
        overrides: Sequence[str],
        allow_import_targets: bool,
        total: int,
        log: Callable[[str], None],
    ) -> dict[int, dict[str, Any]]:
        rows: dict[int, dict[str, Any]] = {}
        for i, planned in runs:
            rows[i] = resolve_and_execute(
                sweep, planned, list(overrides), allow_import_targets
            )
            log_row(log, i, total, rows[i])
        return rows


@dataclass(frozen=True)
class ProcessPool:
    """``parallel`` spawned processes, each limited to its share of the cores'
    threads (numba, BLAS) so that they do not slow each other down.

    Attributes:
        parallel: Processes side by side.
    """

    parallel: int

    def run(
        self,
        sweep: Sweep,
        runs: Sequence[tuple[int, PlannedRun]],
        *,
        overrides: Sequence[str],
        allow_import_targets: bool,
        total: int,
        log: Callable[[str], None],
    ) -> dict[int, dict[str, Any]]:
        threads = max(1, (os.cpu_count() or 1) // self.parallel)
        rows: dict[int, dict[str, Any]] = {}
        with ProcessPoolExecutor(
            self.parallel,
            mp_context=get_context("spawn"),
            initializer=limit_threads,
            initargs=(threads,),
        ) as pool:
            futures = {
                i: pool.submit(
                    resolve_and_execute,
                    sweep,
                    planned,
                    list(overrides),
                    allow_import_targets,
                )
                for i, planned in runs
            }
            for i, future in futures.items():
                rows[i] = future.result()
                log_row(log, i, total, rows[i])
        return rows


def executor_for(
    parallel: int = 1, ray_address: str | None = None, n_runs: int = 2
) -> SweepExecutor:
    """The executor that ``run_sweep``'s ``parallel`` and ``ray_address`` ask for:
    a Ray cluster when an address is given (``"local"``: an embedded one of
    ``parallel`` CPUs), a process pool for ``parallel > 1`` and more than one run,
    else serial."""
    if ray_address is not None:
        from lfbd.cluster_sweep import RayCluster

        return RayCluster(ray_address, parallel)
    if parallel > 1 and n_runs > 1:
        return ProcessPool(parallel)
    return Serial()
