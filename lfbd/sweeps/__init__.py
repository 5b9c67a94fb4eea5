"""Sweeps and ablations: the plan of a sweep's cells, the executors that run them (in
process, in worker processes, on a Ray cluster), the workers, the cluster and its
run-folder snapshots, and the ablation's table and figure.
"""

from lfbd.sweeps._ablation import ablate, run_sweep, summarise
from lfbd.sweeps._cluster import RayCluster
from lfbd.sweeps._executors import SweepExecutor
from lfbd.sweeps._plan import Sweep, load_sweep, plan, resolve

__all__ = [
    "RayCluster",
    "Sweep",
    "SweepExecutor",
    "ablate",
    "load_sweep",
    "plan",
    "resolve",
    "run_sweep",
    "summarise",
]
