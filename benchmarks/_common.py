"""What the benchmarks here share: their command line (``--quick``, ``--repeats``),
timing a call or a command, medians with their spread, and the table and the one JSON
line each prints.

A benchmark is run as a script (``python benchmarks/NAME.py``), so its folder is on
``sys.path`` and it imports this module as ``_common``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

#: A ``planning-multimodal`` run in a fresh process, printing its figures as JSON.
_PLANNING_CHILD = """
import json, resource, sys, time
import lfbd
start = time.perf_counter()
result = lfbd.run("planning-multimodal", overrides=sys.argv[2:], out=sys.argv[1],
                  progress=False)
print(json.dumps({
    "run_wall_s": time.perf_counter() - start,
    "search_s": result.summary["timing"]["search_s"],
    "elites": len(result.archive),
    "valid_elites": result.summary["valid_solutions"],
    "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
}))
"""


def planning_run_in_child(out: Path, overrides: Sequence[str]) -> dict[str, float]:
    """Runs ``planning-multimodal`` with ``overrides`` into ``out`` in a fresh
    process: ``run_wall_s`` (``lfbd.run`` alone, imports excluded), ``search_s``,
    ``elites``, ``valid_elites`` and the child's ``peak_rss_mib``."""
    done = subprocess.run(
        [sys.executable, "-c", _PLANNING_CHILD, str(out), *overrides],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def arguments(
    doc: str, *, quick: str, repeats: int | None = None
) -> argparse.ArgumentParser:
    """A benchmark's parser, described by the first line of its docstring ``doc``,
    with ``--quick`` (what CI runs; ``quick`` says what it does) and, given its
    default, ``--repeats``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=quick)
    if repeats is not None:
        parser.add_argument("--repeats", type=int, default=repeats)
    return parser


def seconds(call: Callable[[], Any]) -> float:
    """The wall-clock seconds ``call()`` takes."""
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def command_seconds(command: Sequence[str]) -> float:
    """The wall-clock seconds a command takes (it must succeed; output captured)."""
    return seconds(lambda: subprocess.run(command, check=True, capture_output=True))


def repeated(call: Callable[[], Any], repeats: int) -> list[float]:
    """The seconds of ``repeats`` calls of ``call()``, one each."""
    return [seconds(call) for _ in range(repeats)]


def per_second(count: int, times: Sequence[float]) -> float:
    """``count`` things done per second, at the median of ``times``."""
    return count / statistics.median(times)


class Figures:
    """Measured values by name, several per name (one per repeat)."""

    def __init__(self) -> None:
        self.values: dict[str, list[float]] = {}

    def add(self, name: str, value: float) -> None:
        self.values.setdefault(name, []).append(value)

    def medians(self) -> dict[str, float]:
        return {name: statistics.median(v) for name, v in self.values.items()}

    def spread(self) -> dict[str, tuple[float, float]]:
        """``(min, max)`` of each figure."""
        return {name: (min(v), max(v)) for name, v in self.values.items()}


def print_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    """A Markdown table."""
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(str(cell) for cell in row) + " |")


def print_json(figures: Mapping[str, Any]) -> None:
    """The benchmark's figures as its last line, one JSON object."""
    print(json.dumps(figures))
