"""How much memory a new allocation can have: what the size guards of lfbd compare
their estimates with (a batch's rollout buffers, a grid archive's cells), so that no
config or file can make lfbd allocate more than the machine has."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path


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
