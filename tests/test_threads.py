"""A process's share of the cores: every thread pool keeps to it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from lfbd.utils._threads import SHARE_VARIABLE, cpu_share


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1


@pytest.mark.parametrize(
    ("value", "expected"),
    [(None, "cores"), ("1", 1), ("999", "cores"), ("0", "cores"), ("two", "cores")],
)
def test_the_share_is_what_limit_threads_said_and_never_more_than_the_cores(
    monkeypatch, value, expected
):
    if value is None:
        monkeypatch.delenv(SHARE_VARIABLE, raising=False)
    else:
        monkeypatch.setenv(SHARE_VARIABLE, value)
    assert cpu_share() == (_cores() if expected == "cores" else expected)


LIMITED = """
import torch, numba
from threadpoolctl import threadpool_info
from lfbd.utils._threads import cpu_share, limit_threads
limit_threads(1)
pools = {i["internal_api"]: i["num_threads"] for i in threadpool_info()}
counts = cpu_share(), torch.get_num_threads(), numba.get_num_threads()
print(*counts, sorted(set(pools.values())))
"""


@pytest.mark.slow
def test_limit_threads_caps_torch_numba_and_blas_in_a_fresh_process():
    pytest.importorskip("torch")
    env = {k: v for k, v in os.environ.items() if k != SHARE_VARIABLE}
    done = subprocess.run(
        [sys.executable, "-c", LIMITED], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["1", "1", "1", "[1]"]
