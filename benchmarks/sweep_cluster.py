"""A sweep serially against the same sweep on Ray sweep workers on a 2-node cluster.

Starts a real multi-node Ray cluster on this machine (``ray.cluster_utils.Cluster``:
a head node without CPUs for the driver, ``--nodes`` worker nodes with one CPU each),
runs the planning rows of the ``encodings`` sweep (top-m and top-m + likelihood on
multimodal / upper / lower: 6 cells x 3 seeds = 18 runs at the paper's budget) once
in this process, one run after another, and once on the cluster, checks that both
give the same results, and prints

- the serial wall time, the cluster wall time and the efficiency
  ``serial / (nodes x cluster wall)``, where ``serial`` is the sweep run in this
  process on one CPU (threads limited to 1: one node's worth of compute; 1.0 means
  the nodes never wait and Ray costs nothing), and the cluster's speed against the
  same serial sweep on this whole 2-core machine;
- how long the sweep workers took to start (their processes and imports, until the
  first run starts; paid once per sweep and node) and the efficiency once they run;
- a projection for the highway rows of Tables 2-3 (18 runs) on N nodes from a
  highway run's measured cost (``--highway-run-min``, minutes per run on 2 CPUs).

It prints a table and, last, one JSON line with every figure::

    python benchmarks/sweep_cluster.py
    python benchmarks/sweep_cluster.py --evaluations 20000   # a quick look
    python benchmarks/sweep_cluster.py --quick   # seed 0 at 2000 evaluations (CI)
    python benchmarks/sweep_cluster.py --profile paper --seeds 0   # longer runs
    python benchmarks/sweep_cluster.py --evaluations 1000000 --no-machine   # ~30 s runs
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from pathlib import Path

from _common import arguments, print_json, seconds

from lfbd.sweeps import load_sweep, run_sweep
from lfbd.utils import limit_threads

DETERMINED = ["cell", "seed", "status", "total_solutions", "valid_solutions"]


def _sweep(evaluations: int | None, profile: str = "hashed", seeds=None):
    sweep = load_sweep("encodings")
    cells = [e for e in sweep.grid["experiment"] if not e.endswith("-vae")]
    settings: dict = {"plots": False}
    if profile == "paper":
        settings["archive"] = {"name": "cvt", "centroids": 10000}
    if evaluations is not None:
        settings.update(evaluations=evaluations, initial_samples=evaluations // 10)
    update = {"grid": {"experiment": cells}, "set": settings}
    if seeds is not None:
        update["seeds"] = seeds
    return sweep.model_copy(update=update)


def _arguments():
    parser = arguments(
        __doc__,
        quick="seed 0 at 2000 evaluations: the same cluster and checks, in seconds",
    )
    parser.add_argument("--nodes", type=int, default=2)
    parser.add_argument("--evaluations", type=int, default=None)
    parser.add_argument(
        "--profile",
        choices=["hashed", "paper"],
        default="hashed",
        help="the runs' archive: hashed (about 1 s per run) or the paper profile, "
        "a CVT archive of 10^4 cells (about 22 s per run, most of it its centroids)",
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=None)
    parser.add_argument(
        "--highway-run-min",
        type=float,
        default=23.5,
        help="minutes per highway-multimodal run at the paper's budget on 2 CPUs",
    )
    parser.add_argument(
        "--no-machine",
        action="store_true",
        help="skip the serial sweep on the whole machine (2 CPUs): a third less time "
        "for long runs; the efficiency needs only the 1-CPU one",
    )
    args = parser.parse_args()
    if args.quick:
        args.evaluations, args.seeds = 2000, [0]
    return args


def _on_a_cluster(sweep, nodes: int, out: Path):
    """The sweep on a local Ray cluster of ``nodes`` 1-CPU nodes: its results, its
    wall time and the seconds until the first run started on a node."""
    import ray
    from ray.cluster_utils import Cluster

    cluster = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 0, "include_dashboard": False},
    )
    for _ in range(nodes):
        cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False, logging_level="ERROR")
    first_start: list[float] = []

    def log(line: str) -> None:
        if "started on node" in line and not first_start:
            first_start.append(time.perf_counter())

    try:
        start = time.perf_counter()
        results = run_sweep(sweep, out=out, ray_address="auto", log=log)
        return results, time.perf_counter() - start, first_start[0] - start
    finally:
        ray.shutdown()
        cluster.shutdown()


def _determined(frame):
    return frame[DETERMINED].sort_values(["cell", "seed"]).reset_index(drop=True)


def main() -> None:
    args = _arguments()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    sweep = _sweep(args.evaluations, args.profile, args.seeds)
    runs = len(sweep.cell_overrides()) * len(sweep.seeds)
    quiet = {"log": lambda line: None}
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        machine_s = None
        if not args.no_machine:
            machine_s = seconds(lambda: run_sweep(sweep, out=root / "machine", **quiet))
        # One node's worth: the same runs on one CPU (numba, BLAS, OpenMP threads).
        limit_threads(1)
        start = time.perf_counter()
        serial = run_sweep(sweep, out=root / "serial", **quiet)
        serial_s = time.perf_counter() - start
        distributed, cluster_s, startup_s = _on_a_cluster(
            sweep, args.nodes, root / "cluster"
        )
    same = _determined(serial).equals(_determined(distributed))
    efficiency = serial_s / (args.nodes * cluster_s)
    steady = serial_s / (args.nodes * (cluster_s - startup_s))
    cells = len(sweep.cell_overrides())
    print(
        f"{runs} planning runs, {cells} cells x {len(sweep.seeds)} seeds, "
        f"{args.profile} archive"
    )
    if machine_s is not None:
        print(f"serial, this process, 2 CPUs  {machine_s:8.1f} s")
    print(f"serial, this process, 1 CPU   {serial_s:8.1f} s  (one node's worth)")
    print(f"{args.nodes} nodes x 1 CPU, Ray actors  {cluster_s:8.1f} s")
    print(f"  of which workers starting   {startup_s:8.1f} s  (until the first run)")
    print(
        f"efficiency                    {efficiency:8.2f}  serial 1 CPU / nodes x wall"
    )
    print(
        f"  once the workers run        {steady:8.2f}  "
        "serial 1 CPU / nodes x (wall - starting)"
    )
    if machine_s is not None:
        print(f"against the whole machine     {machine_s / cluster_s:8.2f}x")
    print(f"same results                {same}")
    projection = {}
    print(
        f"highway rows, 18 runs x {args.highway_run_min} min on 2 CPUs each, projected:"
    )
    for nodes in (1, 2, 3, 6, 9, 18):
        minutes = math.ceil(18 / nodes) * args.highway_run_min
        projection[nodes] = minutes
        print(f"  {nodes:2d} nodes of 2 CPUs: {minutes / 60:5.1f} h")
    print_json(
        {
            "runs": runs,
            "profile": args.profile,
            "nodes": args.nodes,
            "serial_2cpu_s": machine_s,
            "serial_1cpu_s": serial_s,
            "cluster_s": cluster_s,
            "startup_s": startup_s,
            "efficiency": efficiency,
            "efficiency_once_started": steady,
            "same_results": bool(same),
            "highway_projection_min": projection,
        }
    )


if __name__ == "__main__":
    main()
