"""A sweep on a Ray cluster: every (cell, seed) run as a Ray task.

:func:`lfbd.ablation.run_sweep` with ``ray_address`` comes here. The driver (the
process running ``lfbd ablate``) resolves every run's config itself, so a bad cell
fails before anything is submitted, then submits one task per unfinished run,
asking for the sweep's ``resources_per_run`` (default one CPU), and collects the
runs as they finish, in any order.

Where things happen:

- A task runs its experiment into a scratch folder on its node and returns the run
  folder's files (:func:`lfbd.run_folder.pack_run_folder`) through Ray's object
  store; the driver writes them into ``<sweep folder>/runs/<cell>/seed<k>`` with the
  run-folder code. Nothing is left on the worker's disk; nothing but Ray is shared.
- A run's rollouts stay in its task (the ``local`` evaluator), unless its config
  names the ``ray`` evaluator: then its ``workers`` actors join the same cluster, so
  such a run occupies ``resources_per_run`` plus ``workers`` CPUs. Such a cell must
  name ``evaluator.workers``, and the cluster must have that many CPUs to spare.

Losing a node: Ray re-executes a task whose worker process or node died, up to
the sweep's ``max_retries`` times. While a run with a ``checkpoint:`` schedule goes
on, each new checkpoint is sent to :class:`_SnapshotStore`, a small actor pinned to
the driver's node, which writes it into the run's folder in the sweep, re-signed
with the driver's key (:func:`lfbd.checkpoints.countersign`). A re-executed task, or
the task of a restarted sweep, asks the store first and resumes from the newest
checkpoint there; the store hands out only checkpoints signed with the driver's key
and belonging to the run's config. Runs are deterministic per seed and a resumed
run ends with the archive of an uninterrupted one, so the sweep's tables do not
depend on which node ran what, or how often.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from lfbd.ablation import PlannedRun, execute, first_columns, limit_threads
from lfbd.callbacks import Callback, RunContext
from lfbd.checkpoints import countersign, list_checkpoints, signed_by_you
from lfbd.config import ExperimentConfig, load_config
from lfbd.run_folder import (
    RunFolder,
    atomic_write_bytes,
    pack_run_folder,
    unpack_run_folder,
)

__all__ = ["run_on_cluster", "task_options"]

#: The files a resumable snapshot of a run folder holds besides its checkpoint.
_SNAPSHOT_FILES = ("config.yaml", "demos.npz")
#: How often the driver looks for news from the tasks while it waits, seconds.
_POLL_S = 0.5


def _snapshot_of(path: Path, checkpoint: Path) -> dict[str, bytes]:
    """What a run folder needs to be resumed elsewhere: its config, its
    demonstrations and one checkpoint, as packed files."""
    files = {name: (path / name).read_bytes() for name in _SNAPSHOT_FILES}
    files[f"checkpoints/{checkpoint.name}"] = checkpoint.read_bytes()
    return files


class _SnapshotStore:
    """Body of the actor on the driver's node that keeps each unfinished run's
    newest checkpoint in the run's folder of the sweep.

    Args:
        folders: ``{run key: (run folder, config identity)}``.
    """

    def __init__(self, folders: Mapping[str, tuple[str, str]]) -> None:
        self.folders = {
            key: (Path(p), identity) for key, (p, identity) in folders.items()
        }
        self.news: list[tuple[str, str]] = []
        self._fresh: set[str] = set()

    def snapshot(self, key: str) -> dict[str, bytes] | None:
        """The run folder's config, demonstrations and newest checkpoint, when it
        holds a checkpoint of the run's config signed with this user's key."""
        path, identity = self.folders[key]
        newest = list_checkpoints(path / "checkpoints")
        if not newest:
            return None
        if not signed_by_you(newest[0], identity=identity):
            self.news.append(
                (key, f"ignoring {newest[0]}: not this run's, or not signed by you")
            )
            return None
        if not all((path / name).is_file() for name in _SNAPSHOT_FILES):
            return None
        return _snapshot_of(path, newest[0])

    def put(self, key: str, files: dict[str, bytes]) -> None:
        """Writes a task's snapshot: its checkpoint countersigned, the older ones
        removed (the newest two are kept)."""
        path, _ = self.folders[key]
        if key not in self._fresh:  # the first snapshot of this session
            folder = RunFolder.create(path, overwrite=True)
            folder.release()
            self._fresh.add(key)
        for name, data in files.items():
            if name.startswith("checkpoints/"):
                target = path / "checkpoints" / Path(name).name
                target.parent.mkdir(exist_ok=True)
                atomic_write_bytes(target, countersign(data, f"{key} {name}"))
            elif name in _SNAPSHOT_FILES:
                atomic_write_bytes(path / name, data)
        for old in list_checkpoints(path / "checkpoints")[2:]:
            old.unlink(missing_ok=True)
        checkpoint = next(n for n in files if n.startswith("checkpoints/"))
        self.news.append((key, f"checkpoint {Path(checkpoint).stem} kept"))

    def tell(self, key: str, message: str) -> None:
        self.news.append((key, message))

    def drain(self) -> list[tuple[str, str]]:
        news, self.news = self.news, []
        return news


class _ShipCheckpoints(Callback):
    """Sends every new checkpoint of the run in a task to the snapshot store."""

    def __init__(self, store: Any, key: str) -> None:
        self.store = store
        self.key = key
        self.sent: str | None = None

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        if run.path is None:
            return
        newest = list_checkpoints(run.path / "checkpoints")
        if not newest or newest[0].name == self.sent:
            return
        import ray

        ray.get(self.store.put.remote(self.key, _snapshot_of(run.path, newest[0])))
        self.sent = newest[0].name


def _run_task(
    config: dict[str, Any],
    planned: PlannedRun,
    key: str,
    store: Any,
    allow_import_targets: bool,
) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Body of one run's task: the run in a scratch folder, resumed from the
    store's snapshot if it has one; returns the results row and the folder's
    files (none for a failed run)."""
    import ray

    # numba and BLAS threads: the CPUs this task holds, not all of the node's.
    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1.0)
    limit_threads(max(1, int(cpus)))
    node = ray.get_runtime_context().get_node_id()[:8]
    scratch = Path(tempfile.mkdtemp(prefix="lfbd-sweep-"))
    try:
        path = scratch / "run"
        snapshot = ray.get(store.snapshot.remote(key))
        if snapshot is not None:
            path.mkdir()
            unpack_run_folder(snapshot, path)
            checkpoint = next(n for n in snapshot if n.startswith("checkpoints/"))
            news = f"resumed from {Path(checkpoint).stem} on node {node}"
        else:
            news = f"started on node {node}"
        ray.get(store.tell.remote(key, news))
        resolved = load_config(config, allow_import_targets=allow_import_targets)
        row = execute(
            resolved,
            planned,
            path,
            allow_import_targets=allow_import_targets,
            trust_checkpoint=snapshot is not None,  # vetted by the store
            callbacks=[_ShipCheckpoints(store, key)],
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
    runs: Sequence[tuple[int, PlannedRun, ExperimentConfig]],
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
    """Runs ``(position, planned run, resolved config)`` triples as Ray tasks.

    Args:
        runs: The unfinished runs, with their position in the sweep (for the log).
        total: The sweep's number of runs (for the log).
        address: ``"local"`` (an embedded cluster of ``parallel`` CPUs, shut down at
            the end) or a cluster's address (``"auto"``, ``"host:port"``,
            ``"ray://host:port"``), left running. In a process already connected to
            Ray, that connection is used.
        parallel: CPUs of the embedded cluster.
        resources: What each run's task asks for (see :func:`task_options`).
        max_retries: Re-executions of a task whose worker or node died.
        log: Called with one line per event (started, resumed, checkpoint, done).

    Returns:
        ``{position: results row}``.
    """
    from lfbd.evaluators._ray import _import_ray, _join_cluster, init_local_ray

    ray = _import_ray()
    owns = False
    if not ray.is_initialized():
        if address == "local":
            init_local_ray(parallel)
        else:
            _join_cluster(ray, address, connect_timeout_s)
        owns = True
    rows: dict[int, dict[str, Any]] = {}
    try:
        total_cpus = float(ray.cluster_resources().get("CPU", 0))
        names = {f"{p.label}/seed{p.seed}": (i, p) for i, p, _ in runs}
        placeable = []
        for i, planned, config in runs:
            reason = _check_fits(config, resources, total_cpus)
            if reason:
                rows[i] = {
                    **first_columns(planned),
                    "status": "failed",
                    "error": f"{planned.label} seed {planned.seed} cannot run on this "
                    f"cluster: {reason}.",
                }
                _say(log, i, total, planned, f"failed: {rows[i]['error']}")
            else:
                placeable.append((i, planned, config))
        if not placeable:
            return rows
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        here = ray.get_runtime_context().get_node_id()
        store = (
            ray.remote(_SnapshotStore)
            .options(
                num_cpus=0,
                scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=False),
            )
            .remote(
                {
                    f"{p.label}/seed{p.seed}": (str(p.path.resolve()), c.identity)
                    for _, p, c in placeable
                }
            )
        )
        task = ray.remote(_run_task).options(**task_options(resources, max_retries))
        queue = list(placeable)
        pending: dict[Any, tuple[int, PlannedRun, float]] = {}
        while queue or pending:
            # Only what the cluster can run now is submitted: a task waiting in
            # Ray's queue would be handed the CPU its running neighbour lends
            # while it briefly waits on the store, and start a fresh worker.
            free = float(ray.cluster_resources().get("CPU", 0)) - sum(
                cpus for _, _, cpus in pending.values()
            )
            while queue and (not pending or _cpus(queue[0][2], resources) <= free):
                i, planned, config = queue.pop(0)
                ref = task.remote(
                    config.to_dict(),
                    planned,
                    f"{planned.label}/seed{planned.seed}",
                    store,
                    allow_import_targets,
                )
                pending[ref] = (i, planned, _cpus(config, resources))
                free -= pending[ref][2]
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=_POLL_S)
            for key, message in ray.get(store.drain.remote()):
                i, planned = names[key]
                _say(log, i, total, planned, message)
            for ref in ready:
                i, planned, _ = pending.pop(ref)
                rows[i] = _collect(ray, ref, planned)
                status = rows[i]["status"]
                detail = f": {rows[i]['error']}" if rows[i].get("error") else ""
                _say(log, i, total, planned, status + detail)
        ray.kill(store)
        return rows
    finally:
        if owns:
            ray.shutdown()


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
