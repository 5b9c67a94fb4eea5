"""Sweeps and ablations: the plan of a sweep's cells, the executors that run them (in
process, in worker processes, on a Ray cluster), the workers, the cluster and its
run-folder snapshots, and the ablation's table and figure.
"""

from typing import TYPE_CHECKING

from lfbd.utils._lazy import lazy_attributes

if TYPE_CHECKING:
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

__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "ablate": "_ablation",
        "run_sweep": "_ablation",
        "summarise": "_ablation",
        "RayCluster": "_cluster",
        "SweepExecutor": "_executors",
        "Sweep": "_plan",
        "load_sweep": "_plan",
        "plan": "_plan",
        "resolve": "_plan",
    },
)
