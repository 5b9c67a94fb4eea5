"""A sweep serially against the same sweep as Ray tasks on a 2-node cluster.

Starts a real multi-node Ray cluster on this machine (``ray.cluster_utils.Cluster``:
a head node without CPUs for the driver, ``--nodes`` worker nodes with one CPU each),
runs the planning rows of the ``encodings`` sweep (top-m and top-m + likelihood on
multimodal / upper / lower: 6 cells x 3 seeds = 18 runs at the paper's budget) once
in this process, one run after another, and once on the cluster, checks that both
give the same results, and prints

- the serial wall time, the cluster wall time and the efficiency
  ``serial / (nodes x cluster wall)`` (1.0: the nodes never wait and Ray costs
  nothing);
- a projection for the highway rows of Tables 2-3 (18 runs) on N nodes from a
  highway run's measured cost (``--highway-run-min``, minutes per run on 2 CPUs).

It prints a table and, last, one JSON line with every figure::

    python benchmarks/sweep_cluster.py
    python benchmarks/sweep_cluster.py --evaluations 20000   # a quick look
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

from lfbd.ablation import load_sweep, run_sweep

DETERMINED = ["cell", "seed", "status", "total_solutions", "valid_solutions"]


def _sweep(evaluations: int | None):
    sweep = load_sweep("encodings")
    cells = [e for e in sweep.grid["experiment"] if not e.endswith("-vae")]
    update = {"grid": {"experiment": cells}, "set": {"plots": False}}
    if evaluations is not None:
        update["set"] = {
            "plots": False,
            "evaluations": evaluations,
            "initial_samples": evaluations // 10,
        }
    return sweep.model_copy(update=update)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=2)
    parser.add_argument("--evaluations", type=int, default=None)
    parser.add_argument(
        "--highway-run-min",
        type=float,
        default=23.5,
        help="minutes per highway-multimodal run at the paper's budget on 2 CPUs",
    )
    args = parser.parse_args()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray
    from ray.cluster_utils import Cluster

    sweep = _sweep(args.evaluations)
    runs = len(sweep.cell_overrides()) * len(sweep.seeds)
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        start = time.perf_counter()
        serial = run_sweep(sweep, out=root / "serial", log=lambda line: None)
        serial_s = time.perf_counter() - start

        cluster = Cluster(
            initialize_head=True,
            head_node_args={"num_cpus": 0, "include_dashboard": False},
        )
        for _ in range(args.nodes):
            cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False, logging_level="ERROR")
        try:
            start = time.perf_counter()
            distributed = run_sweep(
                sweep, out=root / "cluster", ray_address="auto", log=lambda line: None
            )
            cluster_s = time.perf_counter() - start
        finally:
            ray.shutdown()
            cluster.shutdown()

    def determined(frame):
        return frame[DETERMINED].sort_values(["cell", "seed"]).reset_index(drop=True)

    same = determined(serial).equals(determined(distributed))
    efficiency = serial_s / (args.nodes * cluster_s)
    print(f"{runs} planning runs ({len(sweep.cell_overrides())} cells x 3 seeds)")
    print(f"serial, in this process     {serial_s:8.1f} s")
    print(f"{args.nodes} nodes x 1 CPU, Ray tasks {cluster_s:8.1f} s")
    print(f"efficiency                  {efficiency:8.2f}")
    print(f"same results                {same}")
    projection = {}
    print(
        f"highway rows, 18 runs x {args.highway_run_min} min on 2 CPUs each, projected:"
    )
    for nodes in (1, 2, 3, 6, 9, 18):
        minutes = math.ceil(18 / nodes) * args.highway_run_min
        projection[nodes] = minutes
        print(f"  {nodes:2d} nodes of 2 CPUs: {minutes / 60:5.1f} h")
    print(
        json.dumps(
            {
                "runs": runs,
                "nodes": args.nodes,
                "serial_s": serial_s,
                "cluster_s": cluster_s,
                "efficiency": efficiency,
                "same_results": bool(same),
                "highway_projection_min": projection,
            }
        )
    )


if __name__ == "__main__":
    main()
