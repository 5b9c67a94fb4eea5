"""A process's share of the CPU cores, which every thread pool in it should keep to.

Numba's kernels, BLAS, OpenMP and torch each start as many threads as the machine has
cores. Two such processes side by side (a sweep's workers, a run beside a Ray actor)
then run twice the threads the cores hold, and OpenMP's threads spin while they wait,
slowing each other several-fold. A process that knows its share says so once with
[`limit_threads()`][lfbd.utils.limit_threads] (lfbd does, in every sweep worker and
Ray actor); a plugin that starts a thread pool of its own reads
[`cpu_share()`][lfbd.utils.cpu_share], as the VAE plugin does for torch:

```python
import torch

from lfbd.utils._threads import cpu_share

torch.set_num_threads(cpu_share())
```
"""

from __future__ import annotations

import os
import sys

#: The environment variable that holds a process's share (inherited by its children).
SHARE_VARIABLE = "LFBD_CPU_SHARE"


def _usable_cores() -> int:
    """The cores this process may run on (its affinity mask, else the count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def cpu_share() -> int:
    """How many threads a thread pool of this process should use: the share given by
    [`limit_threads()`][lfbd.utils.limit_threads] (``$LFBD_CPU_SHARE``), else the
    cores this process may run on."""
    value = os.environ.get(SHARE_VARIABLE, "")
    if value.isdigit() and int(value) >= 1:
        return min(int(value), _usable_cores())
    return _usable_cores()


def limit_threads(threads: int) -> None:
    """Caps this process's thread pools at ``threads``: numba's, BLAS/OpenMP's
    (through threadpoolctl), torch's when it is loaded, and any a plugin starts from
    [`cpu_share()`][lfbd.utils.cpu_share]. What a sweep worker or a Ray actor calls
    first, so that processes side by side share the cores instead of each using all
    of them."""
    threads = max(1, int(threads))
    os.environ[SHARE_VARIABLE] = str(threads)
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = str(threads)
    if "numba" not in sys.modules:
        # Once numba is imported, its pool size is fixed: changing the variable
        # then makes its next compilation fail; set_num_threads below suffices.
        os.environ["NUMBA_NUM_THREADS"] = str(threads)
    import numba
    from threadpoolctl import threadpool_limits

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    threadpool_limits(threads)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)
