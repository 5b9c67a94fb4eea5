"""A sweep on a Ray cluster: the (cell, seed) runs on long-lived Ray actors.

[`lfbd.sweeps.run_sweep()`][lfbd.sweeps.run_sweep] with ``ray_address`` comes here.
The driver (the process running ``lfbd ablate``) resolves every run's config itself, so
a bad cell fails before anything is submitted, then starts a pool of
[`SweepWorker`][lfbd.sweeps._workers.SweepWorker] actors, each holding the sweep's
``resources_per_run`` (default one CPU), as many as the cluster has room for, and hands
each idle worker the next unfinished run; it collects the runs as they finish, in any
order. A worker imports lfbd once and runs many runs, one at a time, so a run pays
neither a fresh process's imports nor its first, slower use of the kernels. The pool
grows when the cluster does (a node joining, an autoscaler) and is ended with the
sweep.

Where things happen:

- A worker runs an experiment into a scratch folder on its node and returns the run
  folder's files
  ([`pack_run_folder()`][lfbd.sweeps._snapshots.pack_run_folder]) through Ray's
  object store; the driver writes them into ``<sweep folder>/runs/<cell>/seed<k>`` with
  the run-folder code. Nothing is left on the worker's disk; nothing but Ray is shared.
- A run's rollouts stay in its worker (the ``local`` evaluator), unless its config
  names the ``ray`` evaluator: then its ``workers`` actors join the same cluster, so
  such a run occupies ``resources_per_run`` plus ``workers`` CPUs. Such a cell must
  name ``evaluator.workers``, and the cluster must have that many CPUs to spare: the
  pool is sized so that every worker can hold the largest such run at once.

Losing a node: the driver runs again, on another worker, a run whose worker process
or node died, up to the sweep's ``max_retries`` times. While a run with a
``checkpoint:`` schedule goes
on, each new checkpoint is sent to
[`SnapshotStore`][lfbd.sweeps._snapshots.SnapshotStore], a small actor pinned to the
driver's node, which writes it into the run's folder in the sweep, re-signed with the
driver's key (`lfbd.store._checkpoints.countersign()`). A
run started again, or a run of a restarted sweep, asks the store first and resumes
from the newest checkpoint there; the store hands out only checkpoints signed with the
driver's key and belonging to the run's config. Runs are deterministic per seed and a
resumed run ends with the archive of an uninterrupted one, so the sweep's tables do not
depend on which node ran what, or how often.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from lfbd.config._schema import ExperimentConfig
from lfbd.sweeps._plan import PlannedRun, SweepJob, resolve
from lfbd.sweeps._snapshots import SnapshotStore
from lfbd.sweeps._workers import SweepWorker, WorkerPool, run_key, worker_options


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
    """Runs the unfinished runs of a sweep on a pool of
    [`SweepWorker`][lfbd.sweeps._workers.SweepWorker] actors.

    Args:
        runs: ``(position in the sweep, planned run)`` pairs.
        resolve: A run's resolved config, or its results row when it cannot run
            ([`lfbd.sweeps.resolve()`][lfbd.sweeps.resolve]); called for every run
            before the first starts, so that the snapshot store knows each run's
            folder and config identity from the driver, not from the workers.
        total: The sweep's number of runs (for the log).
        address: ``"local"`` (an embedded cluster of ``parallel`` CPUs, shut down at
            the end) or a cluster's address (``"auto"``, ``"host:port"``,
            ``"ray://host:port"``), left running. In a process already connected to
            Ray, that connection is used.
        parallel: CPUs of the embedded cluster.
        resources: What each worker holds (see
            [`worker_options()`][lfbd.sweeps._workers.worker_options]).
        max_retries: How often a run whose worker or node died is run again.
        log: Called with one line per event (started, resumed, checkpoint, done).

    Returns:
        ``{position: results row}``.
    """
    from lfbd.evaluators import connect_ray

    # First: without Ray installed, this says so in one sentence.
    owns = connect_ray(address, parallel, connect_timeout_s=connect_timeout_s)
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    pool = WorkerPool(
        ray,
        ray.remote(SweepWorker).options(**worker_options(resources)),
        resources,
        max_retries,
        total,
        log,
        allow_import_targets,
    )
    try:
        pool.grow()  # the workers start (and import) while the driver plans
        # The store trusts only what is planned here: each run's folder and identity.
        resolved = {run_key(p): resolve(p) for _, p in runs}
        plan = {
            run_key(p): (str(p.path.resolve()), config.identity)
            for _, p in runs
            if isinstance(config := resolved[run_key(p)], ExperimentConfig)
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
        try:
            return pool.run(runs, lambda planned: resolved[run_key(planned)], store)
        finally:
            ray.kill(store)
    finally:
        pool.end()
        if owns:
            ray.shutdown()


@dataclass(frozen=True)
class RayCluster:
    """The sweep executor that runs the (cell, seed) runs on Ray actors (see the module
    docstring), asking for the sweep's ``resources_per_run`` and retrying up to its
    ``max_retries`` times when a node is lost.

    Attributes:
        address: ``"local"`` (an embedded cluster of ``parallel`` CPUs) or a
            cluster's address, as for
            [`run_on_cluster()`][lfbd.sweeps._cluster.run_on_cluster].
        parallel: CPUs of an embedded cluster.
    """

    address: str
    parallel: int = 1

    def run(self, job: SweepJob) -> dict[int, dict[str, Any]]:
        """See `lfbd.sweeps.SweepExecutor.run()`."""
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
