"""What every test of the repository shares (``tests/``, the plugins' and the example
kit's): each pytest-xdist worker keeps to its share of the cores.

The README's test command runs ``pytest -n 2``: two worker processes on the 2-core
machine. Numba, BLAS/OpenMP and torch would each start a thread per core in both,
four spinning threads on two cores, which slows the pair several-fold; so a worker
takes ``cores // workers`` threads (``lfbd.utils.limit_threads``), and the
processes it starts (the CLI, the tutorials, the benchmarks) inherit that share
through ``LFBD_CPU_SHARE``.
"""

from __future__ import annotations

import os

import pytest


# After pytest-cov's session start (a worker's coverage starts there, so lfbd's own
# imports here are measured) and before collection imports numba.
@pytest.hookimpl(trylast=True)
def pytest_sessionstart(session) -> None:
    workers = os.environ.get("PYTEST_XDIST_WORKER_COUNT", "")
    if not workers.isdigit():
        return  # not an xdist worker: the whole machine is this process's
    from lfbd.utils import cpu_share, limit_threads

    limit_threads(max(1, cpu_share() // int(workers)))
