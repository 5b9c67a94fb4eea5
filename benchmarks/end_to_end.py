"""The whole ``lfbd run planning-multimodal`` command, as a user runs it.

Each repetition is a fresh process (numba's kernel cache warm after a first,
discarded run), median of ``--repeats``; also ``lfbd --help`` and ``lfbd plugins``,
the import of the run loop, and the phases inside ``lfbd.run`` (from the summary's
``timing``). Targets: whole run <= 3.0 s (<= 4.5 s with torch installed), ``--help``
and ``plugins`` <= 0.5 s, search loop <= 0.7 s. Prints a table and one JSON line::

    python benchmarks/end_to_end.py
    python benchmarks/end_to_end.py --without-torch   # as if torch were not installed
    python benchmarks/end_to_end.py --quick   # one repeat of a 2000-evaluation run (CI)

pyribs imports torch whenever it is installed (``ribs.typing``), which costs about a
second here although a planning run never uses it; ``--without-torch`` puts a
``torch`` module that raises ImportError first on the children's path, as on a machine
without torch, so that the 3.0 s target is measured where it applies.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LFBD = [sys.executable, "-m", "lfbd.cli._main"]

CHILD = """
import json, sys, time
start = time.perf_counter()
import lfbd._runner
imported = time.perf_counter()
result = lfbd.run(
    "planning-multimodal", out=sys.argv[1], overrides=sys.argv[2:], progress=False
)
done = time.perf_counter()
print(json.dumps({"import_s": imported - start, "run_s": done - imported,
                  **result.summary["timing"]}))
"""


def timed(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--quick",
        action="store_true",
        help="one repeat of a 2000-evaluation run: the same commands, in seconds",
    )
    parser.add_argument(
        "--without-torch",
        action="store_true",
        help="run the commands as if torch were not installed",
    )
    args = parser.parse_args()
    overrides = ["evaluations=2000", "initial_samples=1000"] if args.quick else []
    if args.quick:
        args.repeats = 1
    sets = [arg for item in overrides for arg in ("--set", item)]
    figures: dict[str, list[float]] = {}

    def add(name: str, value: float) -> None:
        figures.setdefault(name, []).append(value)

    with tempfile.TemporaryDirectory() as tmp:
        if args.without_torch:
            hidden = Path(tmp) / "without-torch"
            hidden.mkdir()
            (hidden / "torch.py").write_text(
                'raise ImportError("hidden by end_to_end.py --without-torch")\n'
            )
            path = os.environ.get("PYTHONPATH")
            os.environ["PYTHONPATH"] = os.pathsep.join(
                [str(hidden), *([path] if path else [])]
            )
        warm = Path(tmp) / "warm"
        subprocess.run(
            [*LFBD, "run", "planning-multimodal", "--out", str(warm), *sets],
            check=True,
            capture_output=True,
        )
        for i in range(args.repeats):
            out = Path(tmp) / f"run{i}"
            add(
                "whole_run_s",
                timed(
                    [
                        *LFBD,
                        "run",
                        "planning-multimodal",
                        "--out",
                        str(out),
                        "--no-progress",
                        *sets,
                    ]
                ),
            )
            add("help_s", timed([*LFBD, "--help"]))
            add("plugins_s", timed([*LFBD, "plugins"]))
            child = subprocess.run(
                [sys.executable, "-c", CHILD, str(Path(tmp) / f"child{i}"), *overrides],
                check=True,
                capture_output=True,
                text=True,
            )
            for key, value in json.loads(child.stdout.strip().splitlines()[-1]).items():
                add(key, value)
    medians = {k: statistics.median(v) for k, v in figures.items()}
    spread = {k: (min(v), max(v)) for k, v in figures.items()}
    torch = importlib.util.find_spec("torch") is not None and not args.without_torch
    targets = {
        "whole_run_s": 4.5 if torch else 3.0,
        "help_s": 0.5,
        "plugins_s": 0.5,
        "search_s": 0.7,
    }
    print(f"| figure (median of {args.repeats}) | seconds | min-max | target |")
    print("|---|---|---|---|")
    for key in (
        "whole_run_s",
        "help_s",
        "plugins_s",
        "import_s",
        "run_s",
        "setup_s",
        "search_s",
        "writing_s",
        "analysis_s",
        "plots_s",
    ):
        if key in medians:
            low, high = spread[key]
            target = f"<= {targets[key]}" if key in targets else ""
            print(f"| {key} | {medians[key]:.2f} | {low:.2f}-{high:.2f} | {target} |")
    print(
        json.dumps(
            {
                "median": medians,
                "min_max": spread,
                "quick": args.quick,
                "torch": torch,
                "cpus": os.cpu_count(),
            }
        )
    )


if __name__ == "__main__":
    main()
