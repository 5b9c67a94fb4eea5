"""The long-lived Ray actors that run a cluster sweep's runs, and the driver's pool
of them (see `lfbd.sweeps._cluster` for the whole picture).

A [`SweepWorker`][lfbd.sweeps._workers.SweepWorker] holds the sweep's
``resources_per_run`` for its whole life and runs one (cell, seed) run after another,
each in a scratch folder on its node, so a run pays neither a fresh process's imports
nor its first, slower use of the kernels. `WorkerPool` keeps as many workers as the
cluster has room for, hands each idle one the next run, and runs again, on another
worker, a run whose worker or node died.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfbd.config._loading import load_config
from lfbd.config._schema import ExperimentConfig
from lfbd.store._run_folder import RunFolder
from lfbd.sweeps._plan import PlannedRun, execute, first_columns
from lfbd.sweeps._snapshots import ShipCheckpoints, pack_run_folder, unpack_run_folder
from lfbd.utils._threads import limit_threads

#: How often the driver looks for news from the workers while it waits, seconds.
_POLL_S = 0.5


class SweepWorker:
    """A Ray actor that runs a sweep's runs one after another on its node, holding
    the sweep's ``resources_per_run`` for its whole life (`WorkerPool` starts and
    ends it)."""

    def __init__(self) -> None:
        import ray

        import lfbd._runner  # noqa: F401  (imported once, before the first run)

        # numba, BLAS and torch threads: the CPUs this worker holds, not the node's.
        cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1.0)
        limit_threads(max(1, int(cpus)))
        self.node = ray.get_runtime_context().get_node_id()[:8]

    def ready(self) -> str:
        """The first eight characters of the worker's node id, once it runs."""
        return self.node

    def run(
        self,
        config: dict[str, Any],
        planned: PlannedRun,
        folder: str,
        store: Any,
        allow_import_targets: bool,
    ) -> tuple[dict[str, Any], dict[str, bytes]]:
        """One run in a scratch folder, resumed from the store's snapshot of the
        sweep's run ``folder`` (on the driver) if it has one; returns the results
        row and the scratch folder's files (none for a failed run)."""
        import ray

        scratch = Path(tempfile.mkdtemp(prefix="lfbd-sweep-"))
        try:
            path = scratch / "run"
            key = run_key(planned)
            resolved = load_config(config, allow_import_targets=allow_import_targets)
            snapshot = ray.get(store.snapshot.remote(key, folder, resolved.identity))
            if snapshot is not None:
                path.mkdir()
                unpack_run_folder(snapshot, path)
                checkpoint = next(n for n in snapshot if n.startswith("checkpoints/"))
                news = f"resumed from {Path(checkpoint).stem} on node {self.node}"
            else:
                news = f"started on node {self.node}"
            ray.get(store.tell.remote(key, news))
            row = execute(
                resolved,
                planned,
                path,
                allow_import_targets=allow_import_targets,
                trust_checkpoint=snapshot is not None,  # vetted by the store
                callbacks=[ShipCheckpoints(store, key, folder)],
            )
            row["node"], row["worker_pid"] = self.node, os.getpid()
            files = pack_run_folder(path) if row["status"] == "done" else {}
            return row, files
        finally:
            shutil.rmtree(scratch, ignore_errors=True)


def worker_options(resources: Mapping[str, float]) -> dict[str, Any]:
    """Ray actor options of a `SweepWorker` holding ``resources`` (``CPU``,
    ``GPU``, ``memory`` in bytes, or custom resources). Ray never restarts it: the
    driver runs a lost worker's run again elsewhere, counting the sweep's
    ``max_retries``."""
    options: dict[str, Any] = {
        "num_cpus": float(resources.get("CPU", 1)),
        "max_restarts": 0,
        "max_task_retries": 0,
    }
    if "GPU" in resources:
        options["num_gpus"] = float(resources["GPU"])
    if "memory" in resources:
        options["memory"] = float(resources["memory"])
    custom = {
        k: float(v) for k, v in resources.items() if k not in ("CPU", "GPU", "memory")
    }
    if custom:
        options["resources"] = custom
    return options


def _cpus(config: ExperimentConfig, resources: Mapping[str, float]) -> float:
    """CPUs a run occupies: its worker's, plus its rollout actors' if it has any."""
    need = float(resources.get("CPU", 1))
    if config.evaluator.name == "ray":
        need += float(config.evaluator.kwargs.get("workers") or 0)
    return need


def _check_fits(
    config: ExperimentConfig, resources: Mapping[str, float], total_cpus: float
) -> str:
    """Why a run cannot be placed on the cluster, or ``""``."""
    if (
        config.evaluator.name == "ray"
        and config.evaluator.kwargs.get("workers") is None
    ):
        return (
            "its evaluator is 'ray' without evaluator.workers: inside a sweep worker "
            "it would start one actor per CPU of the whole cluster; name "
            "evaluator.workers"
        )
    need = _cpus(config, resources)
    if need > total_cpus:
        return (
            f"it needs {need:g} CPUs (resources_per_run plus its rollout workers), "
            f"more than the cluster's {total_cpus:g}"
        )
    return ""


@dataclass
class _Busy:
    """A run in flight on a worker."""

    worker: Any
    position: int
    planned: PlannedRun


@dataclass
class WorkerPool:
    """The driver's side of a cluster sweep: keeps as many workers as the
    cluster has room for, hands each idle one the next run, relays the store's
    news, collects finished runs and runs again those whose worker was lost.

    Attributes:
        ray: The ``ray`` module, connected.
        worker_class: ``ray.remote(SweepWorker)`` with `worker_options()`.
        resources: What each worker holds (the sweep's ``resources_per_run``).
        max_retries: How often a run whose worker or node died is run again.
        total: The sweep's number of runs (for the log).
        log: Called with one line per event (started, resumed, lost, done).
        allow_import_targets: Passed to each run's config loading.
    """

    ray: Any
    worker_class: Any
    resources: Mapping[str, float]
    max_retries: int
    total: int
    log: Callable[[str], None]
    allow_import_targets: bool

    def __post_init__(self) -> None:
        self.idle: list[Any] = []
        self.starting: dict[Any, Any] = {}  # ready() reference -> worker
        self.busy: dict[Any, _Busy] = {}  # run() reference -> what it runs
        self.retries: dict[str, int] = {}
        self.need = float(self.resources.get("CPU", 1))

    def run(
        self,
        runs: Sequence[tuple[int, PlannedRun]],
        resolve: Callable[[PlannedRun], ExperimentConfig | dict[str, Any]],
        store: Any,
    ) -> dict[int, dict[str, Any]]:
        """Runs ``runs`` (``resolve`` gives each one's config or its row) on the
        pool; returns ``{position: results row}``."""
        ray = self.ray
        self.resolve, self.store = resolve, store
        rows: dict[int, dict[str, Any]] = {}
        queue = self._queue_what_can_run(list(runs), rows)
        by_key = {run_key(p): (i, p) for i, p in runs}
        while queue or self.busy:
            self.grow()
            while queue and self.idle:
                self._hand(self.idle.pop(), *queue.pop(0))
            waiting = [*self.busy, *self.starting]
            ready, _ = ray.wait(waiting, num_returns=1, timeout=_POLL_S)
            for key, message in ray.get(store.drain.remote()):
                i, planned = by_key[key]
                _say(self.log, i, self.total, planned, message)
            for ref in ready:
                if ref in self.starting:
                    self._started(ref)
                    continue
                busy = self.busy.pop(ref)
                finished = self._collect(ref, busy)
                if finished is None:  # its worker was lost: run it again, first
                    queue.insert(0, (busy.position, busy.planned))
                    continue
                if queue and self.idle:  # the next run starts before this one's files
                    self._hand(self.idle.pop(), *queue.pop(0))
                rows[busy.position] = _keep(busy.planned, *finished)
                _say(
                    self.log,
                    busy.position,
                    self.total,
                    busy.planned,
                    _status(rows[busy.position]),
                )
        return rows

    def end(self) -> None:
        """Ends every worker (a worker still starting included)."""
        for worker in [*self.idle, *self.starting.values()]:
            self.ray.kill(worker)
        for busy in self.busy.values():
            self.ray.kill(busy.worker)

    def grow(self) -> None:
        """Starts workers while the cluster has room for more (at least one)."""
        while len(self.idle) + len(self.starting) + len(self.busy) < self._wanted():
            worker = self.worker_class.remote()
            self.starting[worker.ready.remote()] = worker

    def _wanted(self) -> int:
        cpus = float(self.ray.cluster_resources().get("CPU", 0))
        return max(1, int(cpus // self.need))

    def _queue_what_can_run(
        self, runs: list[tuple[int, PlannedRun]], rows: dict[int, dict[str, Any]]
    ) -> list[tuple[int, PlannedRun]]:
        """The runs that can run here; a row for each of the others. Sizes the pool
        so that each worker can hold its largest run (rollout actors included)."""
        cpus = float(self.ray.cluster_resources().get("CPU", 0))
        queue = []
        for i, planned in runs:
            config = _placeable(planned, self.resolve(planned), self.resources, cpus)
            if isinstance(config, dict):  # skipped, or failed
                rows[i] = config
                _say(self.log, i, self.total, planned, _status(config))
                continue
            queue.append((i, planned))
            self.need = max(self.need, _cpus(config, self.resources))
        while len(self.idle) + len(self.starting) > self._wanted():  # room for actors
            if self.starting:
                self.ray.kill(self.starting.pop(next(iter(self.starting))))
            else:
                self.ray.kill(self.idle.pop())
        return queue

    def _started(self, ref: Any) -> None:
        worker = self.starting.pop(ref)
        try:
            self.ray.get(ref)
        except self.ray.exceptions.RayError:  # died while starting: forget it
            self.ray.kill(worker)
            return
        self.idle.append(worker)

    def _hand(self, worker: Any, i: int, planned: PlannedRun) -> None:
        config = self.resolve(planned)
        assert isinstance(config, ExperimentConfig)  # vetted by _queue_what_can_run
        ref = worker.run.remote(
            config.to_dict(),
            planned,
            str(planned.path.resolve()),
            self.store,
            self.allow_import_targets,
        )
        self.busy[ref] = _Busy(worker, i, planned)

    def _collect(
        self, ref: Any, busy: _Busy
    ) -> tuple[dict[str, Any], dict[str, bytes]] | None:
        """A finished run's row and files (the worker idle again); ``None`` when
        its worker was lost and the run is to run again."""
        ray, planned = self.ray, busy.planned
        try:
            row, files = ray.get(ref)
        except ray.exceptions.RayTaskError as error:  # raised by lfbd's own code
            self.idle.append(busy.worker)
            return _failed(planned, "it raised in its worker", error), {}
        except ray.exceptions.RayError as error:  # the worker or its node died
            ray.kill(busy.worker)
            key = run_key(planned)
            self.retries[key] = self.retries.get(key, 0) + 1
            if self.retries[key] > self.max_retries:
                return _failed(planned, "the run's task was lost", error), {}
            _say(
                self.log,
                busy.position,
                self.total,
                planned,
                f"its worker was lost ({type(error).__name__}); running it again "
                f"(retry {self.retries[key]} of {self.max_retries})",
            )
            return None
        self.idle.append(busy.worker)
        return row, files


def _keep(
    planned: PlannedRun, row: dict[str, Any], files: dict[str, bytes]
) -> dict[str, Any]:
    """A finished run's row, its run folder written into the sweep's."""
    if files:
        with RunFolder.create(planned.path, overwrite=True) as folder:
            unpack_run_folder(files, folder.path)
    return row


def _placeable(
    planned: PlannedRun,
    config: ExperimentConfig | dict[str, Any],
    resources: Mapping[str, float],
    cpus: float,
) -> ExperimentConfig | dict[str, Any]:
    """The config, or the results row of a run that cannot be placed here."""
    if isinstance(config, dict):
        return config
    reason = _check_fits(config, resources, cpus)
    if not reason:
        return config
    return {
        **first_columns(planned),
        "status": "failed",
        "error": f"{planned.label} seed {planned.seed} cannot run on this cluster: "
        f"{reason}.",
    }


def _status(row: dict[str, Any]) -> str:
    return row["status"] + (f": {row['error']}" if row.get("error") else "")


def run_key(planned: PlannedRun) -> str:
    return f"{planned.label}/seed{planned.seed}"


def _say(
    log: Callable[[str], None], i: int, total: int, planned: PlannedRun, message: str
) -> None:
    log(f"[{i + 1}/{total}] {planned.label} seed {planned.seed}: {message}")


def _failed(planned: PlannedRun, what: str, error: Exception) -> dict[str, Any]:
    """The results row of a run that raised in its worker, or whose retries are
    spent."""
    return {
        **first_columns(planned),
        "status": "failed",
        "error": f"{what}: {type(error).__name__}: "
        f"{str(error).splitlines()[0] if str(error) else ''}",
    }
