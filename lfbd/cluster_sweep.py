"""A sweep on a Ray cluster: every (cell, seed) run as a Ray task.

[`lfbd.ablation.run_sweep()`][lfbd.ablation.run_sweep] with ``ray_address`` comes here.
The driver (the process running ``lfbd ablate``) resolves every run's config itself, so
a bad cell fails before anything is submitted, then submits one task per unfinished run,
asking for the sweep's ``resources_per_run`` (default one CPU), and collects the
runs as they finish, in any order.

Where things happen:

- A task runs its experiment into a scratch folder on its node and returns the run
  folder's files
  ([`pack_run_folder()`][lfbd.cluster_snapshots.pack_run_folder]) through Ray's
  object store; the driver writes them into ``<sweep folder>/runs/<cell>/seed<k>`` with
  the run-folder code. Nothing is left on the worker's disk; nothing but Ray is shared.
- A run's rollouts stay in its task (the ``local`` evaluator), unless its config
  names the ``ray`` evaluator: then its ``workers`` actors join the same cluster, so
  such a run occupies ``resources_per_run`` plus ``workers`` CPUs. Such a cell must
  name ``evaluator.workers``, and the cluster must have that many CPUs to spare.

Losing a node: Ray re-executes a task whose worker process or node died, up to
the sweep's ``max_retries`` times. While a run with a ``checkpoint:`` schedule goes
on, each new checkpoint is sent to
[`SnapshotStore`][lfbd.cluster_snapshots.SnapshotStore], a small actor pinned to the
driver's node, which writes it into the run's folder in the sweep, re-signed with the
driver's key (`lfbd.checkpoints.countersign()`). A
re-executed task, or the task of a restarted sweep, asks the store first and resumes
from the newest checkpoint there; the store hands out only checkpoints signed with the
driver's key and belonging to the run's config. Runs are deterministic per seed and a
resumed run ends with the archive of an uninterrupted one, so the sweep's tables do not
depend on which node ran what, or how often.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfbd.cluster_snapshots import (
    ShipCheckpoints,
    SnapshotStore,
    pack_run_folder,
    unpack_run_folder,
)
from lfbd.config import ExperimentConfig, load_config
from lfbd.run_folder import RunFolder
from lfbd.sweep import (
    PlannedRun,
    SweepJob,
    execute,
    first_columns,
    limit_threads,
    resolve,
)

__all__ = ["RayCluster", "run_on_cluster", "task_options"]

#: How often the driver looks for news from the tasks while it waits, seconds.
_POLL_S = 0.5


def _run_task(
    config: dict[str, Any],
    planned: PlannedRun,
    folder: str,
    store: Any,
    allow_import_targets: bool,
) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Body of one run's task: the run in a scratch folder, resumed from the
    store's snapshot of the sweep's run ``folder`` (on the driver) if it has one;
    returns the results row and the scratch folder's files (none for a failed
    run)."""
    import ray

    # numba and BLAS threads: the CPUs this task holds, not all of the node's.
    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1.0)
    limit_threads(max(1, int(cpus)))
    node = ray.get_runtime_context().get_node_id()[:8]
    scratch = Path(tempfile.mkdtemp(prefix="lfbd-sweep-"))
    try:
        path = scratch / "run"
        key = _key(planned)
        resolved = load_config(config, allow_import_targets=allow_import_targets)
        snapshot = ray.get(store.snapshot.remote(key, folder, resolved.identity))
        if snapshot is not None:
            path.mkdir()
            unpack_run_folder(snapshot, path)
            checkpoint = next(n for n in snapshot if n.startswith("checkpoints/"))
            news = f"resumed from {Path(checkpoint).stem} on node {node}"
        else:
            news = f"started on node {node}"
        ray.get(store.tell.remote(key, news))
        row = execute(
            resolved,
            planned,
            path,
            allow_import_targets=allow_import_targets,
            trust_checkpoint=snapshot is not None,  # vetted by the store
            callbacks=[ShipCheckpoints(store, key, folder)],
        )
        row["node"] = node
        files = pack_run_folder(path) if row["status"] == "done" else {}
        return row, files
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def task_options(resources: Mapping[str, float], max_retries: int) -> dict[str, Any]:
    """Ray task options of a run asking for ``resources`` (``CPU``, ``GPU``,
    ``memory`` in bytes, or custom resources) and retried ``max_retries`` times
    after a worker or node death (never after an exception of the run itself)."""
    options: dict[str, Any] = {
        "num_cpus": float(resources.get("CPU", 1)),
        "max_retries": int(max_retries),
        "retry_exceptions": False,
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
    """CPUs a run occupies: its task's, plus its rollout actors' if it has any."""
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
            "its evaluator is 'ray' without evaluator.workers: inside a sweep task "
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


def run_on_cluster(
    runs: Sequence[tuple[int, PlannedRun]],
    resolve: Callable[[PlannedRun], ExperimentConfig | dict[str, Any]],
    *,
    total: int,
    address: str,
    parallel: int,
    resources: Mapping[str, float],
    max_retries: int,
    log: Callable[[str], None],
    allow_import_targets: bool = False,
    connect_timeout_s: float = 30.0,
) -> dict[int, dict[str, Any]]:
    """Runs the unfinished runs of a sweep as Ray tasks.

    Args:
        runs: ``(position in the sweep, planned run)`` pairs.
        resolve: A run's resolved config, or its results row when it cannot run
            ([`lfbd.sweep.resolve()`][lfbd.sweep.resolve]); called for every run
            before the first starts, so that the snapshot store knows each run's
            folder and config identity from the driver, not from the tasks.
        total: The sweep's number of runs (for the log).
        address: ``"local"`` (an embedded cluster of ``parallel`` CPUs, shut down at
            the end) or a cluster's address (``"auto"``, ``"host:port"``,
            ``"ray://host:port"``), left running. In a process already connected to
            Ray, that connection is used.
        parallel: CPUs of the embedded cluster.
        resources: What each run's task asks for (see
            `task_options()`).
        max_retries: Re-executions of a task whose worker or node died.
        log: Called with one line per event (started, resumed, checkpoint, done).

    Returns:
        ``{position: results row}``.
    """
    from lfbd.evaluators import connect_ray

    # First: without Ray installed, this says so in one sentence.
    owns = connect_ray(address, parallel, connect_timeout_s=connect_timeout_s)
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    try:
        # The store trusts only what is planned here: each run's folder and identity.
        resolved = {_key(p): resolve(p) for _, p in runs}
        plan = {
            _key(p): (str(p.path.resolve()), config.identity)
            for _, p in runs
            if isinstance(config := resolved[_key(p)], ExperimentConfig)
        }
        here = ray.get_runtime_context().get_node_id()
        store: Any = (
            ray.remote(SnapshotStore)
            .options(
                num_cpus=0,
                scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=False),
            )
            .remote(plan)
        )
        task = ray.remote(_run_task).options(**task_options(resources, max_retries))
        dispatch = _Dispatch(
            ray,
            task,
            store,
            lambda planned: resolved[_key(planned)],
            resources,
            total,
            log,
            allow_import_targets,
        )
        rows = dispatch.run(runs)
        ray.kill(store)
        return rows
    finally:
        if owns:
            ray.shutdown()


@dataclass
class _Dispatch:
    """The driver's loop of `run_on_cluster()`: submits what the cluster can run
    now, relays the store's news, collects finished tasks."""

    ray: Any
    task: Any
    store: Any
    resolve: Callable[[PlannedRun], ExperimentConfig | dict[str, Any]]
    resources: Mapping[str, float]
    total: int
    log: Callable[[str], None]
    allow_import_targets: bool

    def run(self, runs: Sequence[tuple[int, PlannedRun]]) -> dict[int, dict[str, Any]]:
        ray = self.ray
        by_key = {_key(p): (i, p) for i, p in runs}
        queue = list(runs)
        pending: dict[Any, tuple[int, PlannedRun, float]] = {}
        rows: dict[int, dict[str, Any]] = {}
        while queue or pending:
            self._submit_what_fits(queue, pending, rows)
            if not pending:
                continue
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=_POLL_S)
            for key, message in ray.get(self.store.drain.remote()):
                i, planned = by_key[key]
                _say(self.log, i, self.total, planned, message)
            for ref in ready:
                i, planned, _ = pending.pop(ref)
                rows[i] = _collect(ray, ref, planned)
                _say(self.log, i, self.total, planned, _status(rows[i]))
        return rows

    def _submit_what_fits(
        self,
        queue: list[tuple[int, PlannedRun]],
        pending: dict[Any, tuple[int, PlannedRun, float]],
        rows: dict[int, dict[str, Any]],
    ) -> None:
        # Only what the cluster can run now is submitted: a task waiting in Ray's
        # queue would be handed the CPU its running neighbour lends while it
        # briefly waits on the store, and start a fresh worker.
        cpus = float(self.ray.cluster_resources().get("CPU", 0))
        busy = sum(need for _, _, need in pending.values())
        per_run = float(self.resources.get("CPU", 1))
        while queue and (not pending or busy + per_run <= cpus):
            i, planned = queue.pop(0)
            config = _placeable(planned, self.resolve(planned), self.resources, cpus)
            if isinstance(config, dict):  # skipped, or failed
                rows[i] = config
                _say(self.log, i, self.total, planned, _status(config))
                continue
            ref = self.task.remote(
                config.to_dict(),
                planned,
                str(planned.path.resolve()),
                self.store,
                self.allow_import_targets,
            )
            pending[ref] = (i, planned, _cpus(config, self.resources))
            busy += pending[ref][2]


@dataclass(frozen=True)
class RayCluster:
    """The sweep executor that runs each (cell, seed) as a Ray task (see the module
    docstring), asking for the sweep's ``resources_per_run`` and retrying up to its
    ``max_retries`` times when a node is lost.

    Attributes:
        address: ``"local"`` (an embedded cluster of ``parallel`` CPUs) or a
            cluster's address, as for
            [`run_on_cluster()`][lfbd.cluster_sweep.run_on_cluster].
        parallel: CPUs of an embedded cluster.
    """

    address: str
    parallel: int = 1

    def run(self, job: SweepJob) -> dict[int, dict[str, Any]]:
        """See `lfbd.sweep_executors.SweepExecutor.run()`."""
        return run_on_cluster(
            job.runs,
            lambda planned: resolve(
                job.sweep, planned, job.overrides, job.allow_import_targets
            ),
            total=job.total,
            address=self.address,
            parallel=self.parallel,
            resources=job.sweep.resources_per_run,
            max_retries=job.sweep.max_retries,
            log=job.log,
            allow_import_targets=job.allow_import_targets,
        )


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


def _key(planned: PlannedRun) -> str:
    return f"{planned.label}/seed{planned.seed}"


def _say(
    log: Callable[[str], None], i: int, total: int, planned: PlannedRun, message: str
) -> None:
    log(f"[{i + 1}/{total}] {planned.label} seed {planned.seed}: {message}")


def _collect(ray: Any, ref: Any, planned: PlannedRun) -> dict[str, Any]:
    """A finished task's row; its run folder written into the sweep's."""
    try:
        row, files = ray.get(ref)
    except ray.exceptions.RayError as error:  # retries spent, or the task itself
        return {
            **first_columns(planned),
            "status": "failed",
            "error": f"the run's task was lost: {type(error).__name__}: "
            f"{str(error).splitlines()[0] if str(error) else ''}",
        }
    if files:
        with RunFolder.create(planned.path, overwrite=True) as folder:
            unpack_run_folder(files, folder.path)
    return row
