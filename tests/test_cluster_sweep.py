"""Sweeps as Ray tasks, on an embedded Ray and on a real multi-node cluster
(``ray.cluster_utils.Cluster``) that loses a node while it runs."""

from __future__ import annotations

import threading

import numpy as np
import pandas as pd
import pytest

import lfbd
from lfbd.store._checkpoints import list_checkpoints, signed_by_you
from lfbd.store._run_folder import RunFolderError
from lfbd.sweeps._ablation import load_sweep, run_sweep
from lfbd.sweeps._snapshots import pack_run_folder, unpack_run_folder
from tests.conftest import REPOSITORY
from tests.helpers import assert_same_archive

# One xdist worker holds every Ray test, so one Ray (or cluster) runs at a time.
pytestmark = pytest.mark.xdist_group("ray")

#: Results columns that a run's seed fixes (timings and the node do not).
DETERMINED = [
    "cell",
    "seed",
    "status",
    "total_solutions",
    "valid_solutions",
    "qd_score",
    "best_reward",
    "evaluations",
]


def write_sweep(folder, *, delay_s=None, checkpoint=False):
    environment = (
        f'{{name: "tests.helpers:SlowPlanningEnvironment", delay_s: {delay_s}}}'
        if delay_s
        else "{name: planning}"
    )
    extra = "\n  checkpoint: {every_iterations: 2}" if checkpoint else ""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "sweep.yaml"
    path.write_text(
        f"""name: two-by-two
base: planning-multimodal
grid:
  encoder.m: [4, 6]
seeds: [0, 1]
set:
  evaluations: 5000
  initial_samples: 1000
  batch_size: 500
  plots: false
  environment: {environment}{extra}
metrics: [total_solutions, valid_solutions]
"""
    )
    return load_sweep(path)


def determined(results: pd.DataFrame) -> pd.DataFrame:
    return results[DETERMINED].sort_values(["cell", "seed"]).reset_index(drop=True)


def test_a_run_folder_travels_as_files(tmp_path):
    run = lfbd.run(
        "planning-multimodal",
        overrides=["evaluations=2000", "initial_samples=1000", "plots=false"],
        out=tmp_path / "a",
        progress=False,
    )
    files = pack_run_folder(tmp_path / "a")
    assert {"config.yaml", "archive.npz", "summary.json", ".lfbd-run"} <= set(files)
    assert not any(".lock" in name for name in files)
    (tmp_path / "b").mkdir()
    unpack_run_folder(files, tmp_path / "b")
    assert_same_archive(run, lfbd.load_run(tmp_path / "b"))
    for bad in ("../escape", "/etc/passwd", "a/../../b", "x\\y", ".lfbd.lock"):
        with pytest.raises(RunFolderError, match="not a plain file name"):
            unpack_run_folder({bad: b""}, tmp_path / "b")
    assert not (tmp_path / "escape").exists()


@pytest.mark.slow
def test_an_embedded_cluster_gives_the_serial_results(tmp_path):
    import ray

    connected = ray.is_initialized()  # a test session's Ray is used, and left
    sweep = write_sweep(tmp_path)
    serial = run_sweep(sweep, out=tmp_path / "serial", log=lambda line: None)
    lines: list[str] = []
    parallel = run_sweep(
        sweep, out=tmp_path / "ray", ray_address="local", parallel=2, log=lines.append
    )
    pd.testing.assert_frame_equal(determined(serial), determined(parallel))
    assert sum("started on node" in line for line in lines) == 4
    # Warm workers: the 4 runs ran in the pool's 2 processes, not one each.
    assert parallel["worker_pid"].nunique() <= 2
    tables = [(tmp_path / k / "table.md").read_text() for k in ("serial", "ray")]
    assert tables[0] == tables[1] and "| m=4 | 2 |" in tables[0]
    # Restarted, nothing runs again.
    again: list[str] = []
    run_sweep(sweep, out=tmp_path / "ray", ray_address="local", log=again.append)
    assert sum("already done" in line for line in again) == 4
    assert ray.is_initialized() == connected


@pytest.mark.slow
def test_a_run_with_its_own_rollout_workers_joins_the_cluster(tmp_path, capsys):
    from lfbd.cli._main import main

    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(
        """name: rollouts
base: planning-multimodal
cells:
  - {label: local}
  - {label: on-actors, evaluator: {name: ray, workers: 1}}
  - {label: no-workers, evaluator: {name: ray}}
seeds: [0]
set: {evaluations: 3000, initial_samples: 1000, plots: false}
"""
    )
    code = main(
        [
            "ablate",
            str(sweep),
            "--ray-address",
            "local",
            "--parallel",
            "2",
            "--out",
            str(tmp_path / "out"),
        ]
    )
    assert code == 1  # one run could not be placed
    err = capsys.readouterr().err
    assert (
        "no-workers seed 0 failed: no-workers seed 0 cannot run on this cluster" in err
    )
    assert "name evaluator.workers" in err
    results = pd.read_csv(tmp_path / "out" / "results.csv").set_index("cell")
    assert results.loc["on-actors", "evaluator"] == "ray"
    for column in ("total_solutions", "valid_solutions", "qd_score"):
        assert results.loc["local", column] == results.loc["on-actors", column]


@pytest.fixture(scope="module")
def cluster_nodes(tmp_path_factory):
    """A head node without CPUs (the driver and the snapshot store) and two worker
    nodes with one CPU each, each with its own checkpoint-signing key, as separate
    machines would have: started once for this module's cluster tests (the
    session's local Ray is shut down meanwhile, and started again after)."""
    pytest.importorskip("ray")
    import ray
    from ray.cluster_utils import Cluster

    from lfbd.evaluators import init_local_ray

    connected = ray.is_initialized()  # the test session's local Ray
    if connected:
        ray.shutdown()
    keys = tmp_path_factory.mktemp("node-keys")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("RAY_USAGE_STATS_ENABLED", "0")
        patch.setenv("PYTHONPATH", str(REPOSITORY))
        cluster = Cluster(
            initialize_head=True,
            head_node_args={
                "num_cpus": 0,
                "include_dashboard": False,
                "_system_config": {
                    "health_check_initial_delay_ms": 0,
                    "health_check_period_ms": 500,
                    "health_check_failure_threshold": 3,
                },
            },
        )
        started = []

        def add_worker():
            """A new machine: a worker node with a key of its own."""
            started.append(
                cluster.add_node(
                    num_cpus=1,
                    env_vars={
                        "LFBD_CONFIG_DIR": str(keys / f"key-{len(started)}"),
                        "PYTHONPATH": str(REPOSITORY),
                    },
                )
            )
            return started[-1]

        workers = [add_worker() for _ in range(2)]
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False, logging_level="ERROR")
        try:
            yield cluster, workers, add_worker
        finally:
            ray.shutdown()
            cluster.shutdown()
            if connected:  # PYTHONPATH still set: the workers get both paths
                init_local_ray(2, pythonpath=[REPOSITORY])


@pytest.fixture
def cluster(cluster_nodes):
    """The module's cluster with both worker nodes up; a node a test removed is
    replaced by a new one afterwards."""
    cluster, workers, add_worker = cluster_nodes
    yield cluster, workers
    for i, node in enumerate(workers):
        if node not in cluster.worker_nodes:
            workers[i] = add_worker()
    cluster.wait_for_nodes()


@pytest.mark.slow
def test_a_sweep_survives_losing_a_node_while_it_runs_a_cell(tmp_path, cluster):
    cluster, workers = cluster
    sweep = write_sweep(tmp_path, delay_s=0.4, checkpoint=True)
    # The reference needs no slow simulator: the delay changes no rollout.
    serial = run_sweep(
        write_sweep(tmp_path / "reference", checkpoint=True),
        out=tmp_path / "serial",
        log=lambda line: None,
    )
    lines: list[str] = []
    removed: list[str] = []

    def log(line: str) -> None:
        lines.append(line)
        # At the first checkpoint of a run, remove the node that runs it.
        if "kept" in line and not removed:
            run = line.split(":")[0]
            started = [x for x in lines if x.startswith(run) and "on node" in x]
            node_id = started[-1].rsplit(" ", 1)[-1]
            victim = next(n for n in workers if n.node_id.startswith(node_id))
            removed.append(run)
            cluster.remove_node(victim, allow_graceful=False)

    results = run_sweep(
        sweep,
        out=tmp_path / "cluster",
        ray_address="auto",
        log=log,
        allow_import_targets=True,
    )
    assert removed, lines
    assert any(
        line.startswith(removed[0]) and "resumed from checkpoint" in line
        for line in lines
    ), lines
    pd.testing.assert_frame_equal(determined(serial), determined(results))
    for cell in ("m=4", "m=6"):
        for seed in (0, 1):
            runs = [
                lfbd.load_run(
                    tmp_path / where / "runs" / cell / f"seed{seed}",
                    allow_import_targets=True,
                )
                for where in ("serial", "cluster")
            ]
            assert_same_archive(*runs)


@pytest.mark.slow
def test_the_snapshot_store_keeps_only_checkpoints_signed_by_the_driver(
    tmp_path, cluster
):
    cluster, _ = cluster
    sweep = write_sweep(tmp_path, delay_s=0.05, checkpoint=True)
    kept: list[str] = []
    sweep_folder = tmp_path / "cluster"

    def log(line: str) -> None:
        if "kept" in line and not kept:  # "[i/n] m=4 seed 0: checkpoint ... kept"
            label, seed = line.split("] ")[1].split(":")[0].split(" seed ")
            newest = list_checkpoints(
                sweep_folder / "runs" / label / f"seed{seed}" / "checkpoints"
            )
            kept.append(str(bool(newest) and signed_by_you(newest[0])))

    run_sweep(
        sweep, out=sweep_folder, ray_address="auto", log=log, allow_import_targets=True
    )
    # Written on a node with another key, countersigned by the driver's store.
    assert kept == ["True"]


@pytest.mark.slow
def test_ray_evaluator_survives_losing_a_node_mid_batch(cluster):
    cluster, workers = cluster
    from lfbd.callbacks import Callback

    class RemoveANode(Callback):
        def on_iteration(self, run, record):
            if record["iteration"] == 3:
                timer = threading.Timer(0.2, cluster.remove_node, (workers[1], False))
                timer.start()

    overrides = [
        "evaluations=6000",
        "initial_samples=1000",
        "batch_size=500",
        'environment={name: "tests.helpers:SlowPlanningEnvironment", delay_s: 0.3}',
    ]
    local = lfbd.run(
        "planning-multimodal",
        overrides=overrides,
        save=False,
        progress=False,
        allow_import_targets=True,
    )
    distributed = lfbd.run(
        "planning-multimodal",
        overrides=[*overrides, "evaluator.name=ray", "evaluator.workers=2"],
        save=False,
        progress=False,
        allow_import_targets=True,
        callbacks=[RemoveANode()],
    )
    assert len(lfbd_nodes_alive()) == 2  # the head and one worker
    assert_same_archive(local, distributed)
    np.testing.assert_array_equal(
        local.metrics["archive_size"], distributed.metrics["archive_size"]
    )


def lfbd_nodes_alive() -> list:
    import ray

    return [n for n in ray.nodes() if n["Alive"]]
