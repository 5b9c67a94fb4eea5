"""How much memory a new allocation can have: what the size guards of lfbd compare
their estimates with (a batch's rollout buffers, a grid archive's cells), so that no
config or file can make lfbd allocate more than the machine has."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from lfbd.errors import LfbdError


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux's ``MemAvailable``),
    else the machine's total memory, else None when neither can be read."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    with contextlib.suppress(AttributeError, ValueError, OSError):
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return None


class MemoryBudgetError(LfbdError, MemoryError):
    """An allocation a config or a file asks for would take more than half the
    memory available; the message names the value and the estimate."""


def check_allocation(nbytes: float, what: str) -> None:
    """Refuses an allocation of about ``nbytes`` bytes that is more than half the
    memory available (`available_memory`; nothing is refused where that is unknown).

    Args:
        nbytes: The estimate.
        what: What asks for it, naming the value at fault (``"n_states =
            30000000: 1000 rollouts"``).

    Raises:
        MemoryBudgetError: One sentence with ``what`` and both sizes.
    """
    available = available_memory()
    if available is not None and nbytes > available / 2:
        raise MemoryBudgetError(
            f"{what} need about {nbytes / 2**30:,.1f} GiB of memory, more than half "
            f"the {available / 2**30:.1f} GiB available."
        )
