"""lfbd's own scale-out overhead, measured where the cores are not the limit.

Starts a Ray cluster on this machine (``ray.cluster_utils.Cluster``: a head without
CPUs for the driver and ``--nodes`` nodes of ``--cpus-per-node`` logical CPUs each,
2 x 8 by default) and uses an environment whose rollouts sleep (``--sleep-ms`` each,
no CPU while they wait), so that 16 workers can be busy on 2 cores. What is left
between the measured and the ideal throughput is lfbd's and Ray's cost, not the
simulator's. For 1, 2, 4, 8 and 16 workers it prints

- **evaluator**: batches of ``--batch`` rollouts on a `RayEvaluator`;
- **run**: a whole planning run (``lfbd.run``, ``batch_size = --batch``) on the same
  cluster, so the driver's ask / encode / tell and archive insertion sit between
  the batches;

each as rollouts per second against the ideal (``workers / sleep``), the efficiency
(measured / ideal) and the driver's CPU seconds per 10^5 evaluations. Then a sweep
of ``--sweep-runs`` sleeping runs on as many sweep workers as the cluster has CPUs
(``lfbd.sweeps.run_sweep`` with ``ray_address``): its efficiency is the runs' total
sleep over ``workers x wall``, once the workers run (after each worker's start,
imports included, which on this machine are 16 processes importing on 2 cores) and
as a whole. It draws ``scale_out.png`` (``--figure``) and ends with one JSON line
holding ``rollout_efficiency_16`` (the whole run's) and ``sweep_efficiency_16``::

    python benchmarks/scale_out.py
    python benchmarks/scale_out.py --quick   # 2 nodes x 1 CPU, small batches (CI)
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import arguments, print_json, print_table

from lfbd.callbacks import Callback

HERE = Path(__file__).resolve().parent
SLEEPING = "_costly_environment:SleepingPlanningEnvironment"


def _arguments():
    parser = arguments(
        __doc__, quick="2 nodes x 1 CPU, 1-2 workers, batches of 200 (seconds)"
    )
    parser.add_argument("--nodes", type=int, default=2)
    parser.add_argument("--cpus-per-node", type=int, default=8)
    parser.add_argument("--sleep-ms", type=float, default=5.0)
    parser.add_argument("--batch", type=int, default=2000)
    parser.add_argument(
        "--seconds-per-size",
        type=float,
        default=10.0,
        help="ideal rollout time measured per worker count, each of evaluator and run",
    )
    parser.add_argument("--sweep-runs", type=int, default=32)
    parser.add_argument(
        "--sweep-evaluations",
        type=int,
        default=10_000,
        help="evaluations per sweep run (times --sleep-ms: its ideal length)",
    )
    parser.add_argument("--figure", type=Path, default=Path("scale_out.png"))
    args = parser.parse_args()
    if args.quick:
        args.cpus_per_node, args.batch, args.sleep_ms = 1, 200, 2.0
        args.seconds_per_size, args.sweep_runs, args.sweep_evaluations = 0.4, 4, 300
    return args


def _start_cluster(nodes: int, cpus_per_node: int):
    """A head without CPUs (the driver's) and ``nodes`` nodes; this process joined."""
    import ray
    from ray.cluster_utils import Cluster

    # The nodes' workers import the sleeping environment from here.
    os.environ["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(HERE), os.environ.get("PYTHONPATH", "")) if p
    )
    cluster = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 0, "include_dashboard": False},
    )
    for _ in range(nodes):
        cluster.add_node(num_cpus=cpus_per_node)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False, logging_level="ERROR")
    return cluster


def _worker_counts(cpus: int) -> list[int]:
    return [w for w in (1, 2, 4, 8, 16) if w <= cpus]


def _batches(workers: int, args) -> int:
    """Batches that keep ``workers`` busy for about ``--seconds-per-size``."""
    ideal_batch_s = args.batch * args.sleep_ms / 1000 / workers
    return max(2, round(args.seconds_per_size / ideal_batch_s))


def _figures(workers, evaluations, wall_s, driver_cpu_s, sleep_ms) -> dict:
    ideal = workers * 1000 / sleep_ms
    measured = evaluations / wall_s
    return {
        "per_s": measured,
        "ideal_per_s": ideal,
        "efficiency": measured / ideal,
        "driver_cpu_s_per_1e5": driver_cpu_s / evaluations * 1e5,
    }


def _evaluator(workers: int, args) -> dict:
    """Batches on a `RayEvaluator` of ``workers`` actors, after one warm-up batch."""
    from lfbd.envs import EnvironmentSpec
    from lfbd.evaluators import RayEvaluator, rollout_seeds

    spec = EnvironmentSpec(SLEEPING, {"sleep_ms": args.sleep_ms})
    rng = np.random.default_rng(0)
    params = rng.uniform(-5, 5, size=(args.batch, 6))
    seeds = rollout_seeds(0, 0, args.batch)
    batches = _batches(workers, args)
    with RayEvaluator(spec, workers=workers) as evaluator:
        evaluator.evaluate(params, seeds)  # warm-up: each actor's first rollouts
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(batches):
            evaluator.evaluate(params, seeds)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return _figures(workers, batches * args.batch, wall, cpu, args.sleep_ms)


class _Stamps(Callback):
    """Notes the wall and CPU clocks at every iteration."""

    def __init__(self) -> None:
        self.stamps: list[tuple[int, float, float]] = []

    def on_iteration(self, run, record) -> None:
        self.stamps.append(
            (record["evaluations"], time.perf_counter(), time.process_time())
        )


def _run(workers: int, args, out: Path) -> dict:
    """A whole planning run on ``workers`` actors; timed from its first batch's end
    (the actors warm) to its last batch's."""
    import lfbd

    batches = _batches(workers, args)
    stamps = _Stamps()
    lfbd.run(
        "planning-multimodal",
        {
            "environment.name": SLEEPING,
            "environment.sleep_ms": args.sleep_ms,
            "evaluator": {"name": "ray", "workers": workers},
            "batch_size": args.batch,
            "initial_samples": args.batch,
            "evaluations": args.batch * (1 + batches),
            "plots": False,
        },
        out=out,
        progress=False,
        allow_import_targets=True,
        callbacks=[stamps],
    )
    (e0, w0, c0), (e1, w1, c1) = stamps.stamps[0], stamps.stamps[-1]
    return _figures(workers, e1 - e0, w1 - w0, c1 - c0, args.sleep_ms)


def _sweep(args, workers: int, out: Path) -> dict:
    """``--sweep-runs`` sleeping runs on the cluster's sweep workers."""
    from lfbd.sweeps import Sweep, run_sweep

    sweep = Sweep(
        name="scale-out",
        grid={"experiment": ["planning-multimodal"]},
        seeds=list(range(args.sweep_runs)),
        set={
            "environment.name": SLEEPING,
            "environment.sleep_ms": args.sleep_ms,
            "evaluations": args.sweep_evaluations,
            "initial_samples": args.sweep_evaluations // 10,
            "plots": False,
        },
    )
    starts: list[float] = []

    def log(line: str) -> None:
        if "started on node" in line:
            starts.append(time.perf_counter())

    start = time.perf_counter()
    cpu = time.process_time()
    results = run_sweep(
        sweep, out=out, ray_address="auto", allow_import_targets=True, log=log
    )
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu
    assert (results["status"] == "done").all(), results.get("error")
    end = start + wall
    work_s = args.sweep_runs * args.sweep_evaluations * args.sleep_ms / 1000
    # Worker k is ready when the k-th run starts (its first run, in the first round).
    ready = sorted(starts)[:workers]
    available = sum(end - t for t in ready)
    return {
        "wall_s": wall,
        "ideal_s": work_s / workers,
        "efficiency": work_s / (workers * wall),
        "efficiency_once_started": work_s / available,
        "last_worker_ready_s": ready[-1] - start,
        "driver_cpu_s": cpu,
    }


def _plot(sizes, evaluator, run, sweep, args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
    axis.plot(
        sizes, [evaluator[w]["efficiency"] for w in sizes], "o-", label="evaluator"
    )
    axis.plot(sizes, [run[w]["efficiency"] for w in sizes], "s-", label="whole run")
    top = sizes[-1]
    axis.plot(
        [top],
        [sweep["efficiency_once_started"]],
        "D",
        label=f"sweep of runs on {top} workers (once started)",
    )
    axis.plot([top], [sweep["efficiency"]], "d", mfc="none", label="sweep, whole")
    axis.axhline(0.9, color="grey", linestyle=":", label="target 0.9")
    axis.set_xscale("log", base=2)
    axis.set_xticks(sizes, [str(w) for w in sizes])
    axis.set_ylim(0, 1.05)
    axis.set_xlabel("workers (logical CPUs; rollouts sleep, no CPU)")
    axis.set_ylabel("efficiency (measured / ideal throughput)")
    axis.legend(loc="lower left")
    axis.set_title(
        f"{args.nodes} nodes x {args.cpus_per_node} logical CPUs on {os.cpu_count()} "
        f"cores; rollouts sleep {args.sleep_ms:g} ms, batches of {args.batch}",
        fontsize=10,
    )
    figure.savefig(args.figure, dpi=120)
    plt.close(figure)


def main() -> None:
    args = _arguments()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    sys.path.insert(0, str(HERE))
    import ray

    cpus = args.nodes * args.cpus_per_node
    sizes = _worker_counts(cpus)
    cluster = _start_cluster(args.nodes, args.cpus_per_node)
    try:
        with tempfile.TemporaryDirectory() as scratch:
            root = Path(scratch)
            evaluator = {w: _evaluator(w, args) for w in sizes}
            run = {w: _run(w, args, root / f"run{w}") for w in sizes}
            sweep = _sweep(args, cpus, root / "sweep")
    finally:
        ray.shutdown()
        cluster.shutdown()

    print(
        f"{args.nodes} nodes x {args.cpus_per_node} logical CPUs, rollouts sleeping "
        f"{args.sleep_ms:g} ms, batches of {args.batch}"
    )
    rows = []
    for name, figures in (("evaluator", evaluator), ("run", run)):
        for w in sizes:
            f = figures[w]
            rows.append(
                (
                    name,
                    w,
                    f"{f['per_s']:,.0f}",
                    f"{f['ideal_per_s']:,.0f}",
                    f"{f['efficiency']:.3f}",
                    f"{f['driver_cpu_s_per_1e5']:.2f}",
                )
            )
    print_table(
        ["what", "workers", "rollouts/s", "ideal", "efficiency", "driver CPU s/1e5"],
        rows,
    )
    print(
        f"sweep: {args.sweep_runs} runs x {args.sweep_evaluations} evaluations on "
        f"{cpus} sweep workers: {sweep['wall_s']:.1f} s (ideal {sweep['ideal_s']:.1f} "
        f"s), efficiency {sweep['efficiency']:.3f} whole, "
        f"{sweep['efficiency_once_started']:.3f} once the workers run (the last was "
        f"ready after {sweep['last_worker_ready_s']:.1f} s); driver CPU "
        f"{sweep['driver_cpu_s']:.1f} s"
    )
    _plot(sizes, evaluator, run, sweep, args)
    print(f"figure: {args.figure}")
    top = sizes[-1]
    print_json(
        {
            "nodes": args.nodes,
            "cpus_per_node": args.cpus_per_node,
            "sleep_ms": args.sleep_ms,
            "batch": args.batch,
            "evaluator": {str(w): evaluator[w] for w in sizes},
            "run": {str(w): run[w] for w in sizes},
            "sweep": sweep,
            f"rollout_efficiency_{top}": run[top]["efficiency"],
            f"evaluator_efficiency_{top}": evaluator[top]["efficiency"],
            f"sweep_efficiency_{top}": sweep["efficiency_once_started"],
            f"sweep_efficiency_{top}_whole": sweep["efficiency"],
        }
    )


if __name__ == "__main__":
    main()
