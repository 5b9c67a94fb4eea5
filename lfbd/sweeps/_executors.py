"""Where a sweep's runs execute: strategies behind one interface.

An executor takes the unfinished ``(position, planned run)`` pairs of a sweep and
returns their results rows by position;
[`lfbd.sweeps.run_sweep()`][lfbd.sweeps.run_sweep] plans the sweep, hands the runs
to one executor and tabulates the rows, knowing nothing of how they ran. Three ship
with lfbd: [`Serial`][lfbd.sweeps._executors.Serial] (one after another, in this
process), [`ProcessPool`][lfbd.sweeps._executors.ProcessPool] (``parallel`` spawned
processes sharing the cores) and ``RayCluster`` (long-lived Ray actors running the runs,
`lfbd.sweeps._cluster`). A new executor is a class with the same ``run`` method.
"""

from __future__ import annotations

import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Protocol

from lfbd.callbacks import Callback, InterruptHandler, RunContext
from lfbd.errors import RunInterrupted
from lfbd.sweeps._plan import SweepJob, log_row, resolve_and_execute
from lfbd.utils._threads import limit_threads


class SweepExecutor(Protocol):
    """Runs a sweep's unfinished runs; see the module docstring."""

    def run(self, job: SweepJob) -> dict[int, dict[str, Any]]:
        """Resolves and runs each of ``job.runs``; returns ``{position: results
        row}`` (a run that fails is a row, never an error)."""
        ...


def interrupted_sweep(job: SweepJob, finished: int, signum: int) -> RunInterrupted:
    """What a sweep stopped by Ctrl-C or SIGTERM raises: how far it got and how to
    go on (the same command: finished runs are kept, stopped ones resume from their
    checkpoints)."""
    return RunInterrupted(
        None,
        f"Interrupted: {finished} of the {len(job.runs)} runs to do finished, the "
        "others stopped at a checkpoint; run the same lfbd ablate command again to go "
        "on.",
        signum=signum,
    )


@dataclass(frozen=True)
class Serial:
    """One run after another, in this process."""

    def run(self, job: SweepJob) -> dict[int, dict[str, Any]]:
        rows: dict[int, dict[str, Any]] = {}
        for i, planned in job.runs:
            try:
                rows[i] = job.resolve_and_execute(planned)
            except RunInterrupted as stop:  # the run in flight is checkpointed
                raise interrupted_sweep(job, len(rows), stop.signum) from None
            log_row(job.log, i, job.total, rows[i])
        return rows


@dataclass(frozen=True)
class ProcessPool:
    """``parallel`` spawned processes, each limited to its share of the cores'
    threads (numba, BLAS) so that they do not slow each other down.

    The workers never outlive the sweep: Ctrl-C or SIGTERM to the driver asks every
    run in flight to stop after its batch (each is checkpointed, as a run stopped by
    Ctrl-C is), starts no further run, and ends the workers; on Linux a worker
    also gets SIGTERM when its driver dies of anything, ``kill -9`` included.

    Attributes:
        parallel: Processes side by side.
        grace_s: How long stopping runs may take to checkpoint before their
            workers are ended.
    """

    parallel: int
    grace_s: float = 120.0

    def run(self, job: SweepJob) -> dict[int, dict[str, Any]]:
        context = get_context("spawn")
        stop = context.Event()
        threads = max(1, (os.cpu_count() or 1) // self.parallel)
        rows: dict[int, dict[str, Any]] = {}
        workers: list[Any] = []
        pool = ProcessPoolExecutor(
            self.parallel,
            mp_context=context,
            initializer=_start_worker,
            initargs=(threads, stop, os.getpid()),
        )
        try:
            with InterruptHandler() as signals:  # a second signal: stop at once
                pending: dict[int, Future] = {
                    i: pool.submit(
                        _run_in_worker,
                        job.sweep,
                        planned,
                        list(job.overrides),
                        job.allow_import_targets,
                    )
                    for i, planned in job.runs
                }
                # The workers, spawned by the submits (shutdown() forgets them).
                workers = list((getattr(pool, "_processes", None) or {}).values())
                while pending and not signals.requested:
                    wait(pending.values(), timeout=0.2, return_when=FIRST_COMPLETED)
                    for i in [i for i, f in pending.items() if f.done()]:
                        rows[i] = pending.pop(i).result()
                        log_row(job.log, i, job.total, rows[i])
                if signals.requested:
                    stop.set()  # runs in flight end after their batch, checkpointed
                    pool.shutdown(wait=False, cancel_futures=True)
                    wait(pending.values(), timeout=self.grace_s)
                    finished = len(rows) + sum(
                        _finished(f) for f in pending.values() if f.done()
                    )
                    raise interrupted_sweep(job, finished, signals.signum or 2)
            pool.shutdown(wait=True)
        finally:
            _end_workers(pool, workers)
        return rows


#: The stop event of this worker process (set by its driver on Ctrl-C or SIGTERM),
#: and its driver's process id.
_STOP: Any = None
_DRIVER: int | None = None


def _start_worker(threads: int, stop: Any, driver: int) -> None:
    """Initialises a pool worker: its stop event, death with its driver, its share
    of the threads."""
    global _STOP, _DRIVER
    _STOP, _DRIVER = stop, driver
    # Ctrl-C reaches the whole process group: a run in flight handles it (its own
    # handler, as in `lfbd run`); an idle worker waits for its driver's word.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)
        if os.getppid() != driver:  # the driver died before the call above
            os._exit(1)
    limit_threads(threads)


class StopWhenSet(Callback):
    """Asks the run to stop (it is then checkpointed) once ``event`` is set."""

    def __init__(self, event: Any) -> None:
        self.event = event

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        if self.event.is_set():
            run.stop_requested = True


def _run_in_worker(
    sweep: Any, planned: Any, overrides: list[str], allow_import_targets: bool
) -> dict[str, Any] | None:
    """One (cell, seed) in a pool worker; None when the sweep was stopped first."""
    if _STOP is not None and _STOP.is_set():
        return None
    callbacks = [StopWhenSet(_STOP)] if _STOP is not None else []
    try:
        return resolve_and_execute(
            sweep, planned, overrides, allow_import_targets, callbacks=callbacks
        )
    finally:
        if _DRIVER is not None and os.getppid() != _DRIVER:
            # The driver died (its SIGTERM stopped this run at a checkpoint): no
            # one will read the result or send more work.
            os._exit(1)


def _finished(future: Future) -> bool:
    """Whether a run that was in flight when the sweep stopped finished anyway."""
    return (
        not future.cancelled()
        and future.exception() is None
        and future.result() is not None
    )


def _end_workers(
    pool: ProcessPoolExecutor, processes: list[Any], timeout: float = 10.0
) -> None:
    """Shuts ``pool`` down; its worker ``processes`` still alive are terminated,
    then killed."""
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout)
        if process.is_alive():
            process.kill()
            process.join(timeout)


def executor_for(parallel: int, ray_address: str | None, n_runs: int) -> SweepExecutor:
    """The executor that ``run_sweep``'s ``parallel`` and ``ray_address`` ask for:
    a Ray cluster when an address is given (``"local"``: an embedded one of
    ``parallel`` CPUs), a process pool for ``parallel > 1`` and more than one run,
    else serial."""
    if ray_address is not None:
        from lfbd.sweeps._cluster import RayCluster

        return RayCluster(ray_address, parallel)
    if parallel > 1 and n_runs > 1:
        return ProcessPool(parallel)
    return Serial()
