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
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Protocol

from lfbd.sweep import SweepJob, limit_threads, log_row, resolve_and_execute

__all__ = ["ProcessPool", "Serial", "SweepExecutor", "executor_for"]


class SweepExecutor(Protocol):
    """Runs a sweep's unfinished runs; see the module docstring."""

    def run(self, job: SweepJob) -> dict[int, dict[str, Any]]:
        """Resolves and runs each of ``job.runs``; returns ``{position: results
        row}`` (a run that fails is a row, never an error)."""
        ...


@dataclass(frozen=True)
class Serial:
    """One run after another, in this process."""

    def run(self, job: SweepJob) -> dict[int, dict[str, Any]]:
        rows: dict[int, dict[str, Any]] = {}
        for i, planned in job.runs:
            rows[i] = job.resolve_and_execute(planned)
            log_row(job.log, i, job.total, rows[i])
        return rows


@dataclass(frozen=True)
class ProcessPool:
    """``parallel`` spawned processes, each limited to its share of the cores'
    threads (numba, BLAS) so that they do not slow each other down.

    Attributes:
        parallel: Processes side by side.
    """

    parallel: int

    def run(self, job: SweepJob) -> dict[int, dict[str, Any]]:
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
                    job.sweep,
                    planned,
                    list(job.overrides),
                    job.allow_import_targets,
                )
                for i, planned in job.runs
            }
            for i, future in futures.items():
                rows[i] = future.result()
                log_row(job.log, i, job.total, rows[i])
        return rows


def executor_for(parallel: int, ray_address: str | None, n_runs: int) -> SweepExecutor:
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
