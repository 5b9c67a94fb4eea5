"""The whole ``lfbd run planning-multimodal`` command, as a user runs it, and the
commands that read its run folder afterwards.

Each repetition is a fresh process (numba's kernel cache warm after a first,
discarded run), median of ``--repeats``; also ``lfbd --help`` and ``lfbd plugins``,
the import of the run loop, and the phases inside ``lfbd.run`` (from the summary's
``timing``). The import floor, a fresh ``python -c "import ribs.archives,
sklearn.mixture, numba"`` (libraries lfbd cannot do without), is timed in the same
repeats, and the whole run's own cost is the whole run minus that floor: a machine's
speed changes from day to day, the command's cost above its floor much less. Targets:
whole run <= floor + 1.5 s, ``--help`` and ``plugins`` <= 0.5 s, search loop <= 0.7
s. The reading commands (``lfbd search --likelihood most``, ``lfbd analyse``, ``lfbd
report`` and every ``lfbd plot --kind``) run on that run's folder (54 724 elites at
the paper's budget), each as a whole command against the same floor: target floor +
2 s each. Prints a table and one JSON line::

    python benchmarks/end_to_end.py
    python benchmarks/end_to_end.py --without-torch   # as if torch were not installed
    python benchmarks/end_to_end.py --quick   # one unwarmed 2000-evaluation repeat (CI)

pyribs imports torch whenever it is installed (``ribs.typing``), which costs about a
second here although a planning run never uses it; ``--without-torch`` puts a
``torch`` module that raises ImportError first on the children's path, as on a machine
without torch, so that the run is measured as it is where torch is not installed.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import Figures, arguments, command_seconds, print_json, print_table

LFBD = [sys.executable, "-m", "lfbd.cli"]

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


#: The libraries whose import every planning run pays, whatever lfbd does.
FLOOR = [sys.executable, "-c", "import ribs.archives, sklearn.mixture, numba"]

#: The commands that read a finished run's folder, by figure name.
READING = {
    "search_command": ["search", "{run}", "--likelihood", "most"],
    "analyse": ["analyse", "{run}"],
    "report": ["report", "{run}"],
    "plot_run": ["plot", "{run}", "--kind", "run"],
    "plot_archive": ["plot", "{run}", "--kind", "archive"],
    "plot_growth": ["plot", "{run}", "--kind", "growth"],
}

TARGETS = {
    "above_floor_s": 1.5,
    **{f"{name}_above_floor_s": 2.0 for name in READING},
    "help_s": 0.5,
    "plugins_s": 0.5,
    "search_s": 0.7,
}
SHOWN = (
    "whole_run_s",
    "floor_s",
    "above_floor_s",
    "help_s",
    "plugins_s",
    "import_s",
    "run_s",
    "setup_s",
    "search_s",
    "writing_s",
    "analysis_s",
    "plots_s",
    *(f"{name}_above_floor_s" for name in READING),
)


def _hide_torch(folder: Path) -> None:
    """Puts a ``torch`` that raises ImportError first on the children's path."""
    folder.mkdir()
    (folder / "torch.py").write_text(
        'raise ImportError("hidden by end_to_end.py --without-torch")\n'
    )
    path = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([str(folder), *([path] if path else [])])


def _measure(repeats: int, overrides: list[str], tmp: Path, warm: bool) -> Figures:
    """The commands, each repeat in fresh processes, after one discarded warm run
    (``warm``; numba's kernels cached)."""
    sets = [arg for item in overrides for arg in ("--set", item)]
    run = [*LFBD, "run", "planning-multimodal", *sets, "--out"]
    if warm:
        subprocess.run([*run, str(tmp / "warm")], check=True, capture_output=True)
    figures = Figures()
    for i in range(repeats):
        out = str(tmp / f"run{i}")
        floor = command_seconds(FLOOR)
        whole = command_seconds([*run, out, "--no-progress"])
        figures.add("floor_s", floor)
        figures.add("whole_run_s", whole)
        figures.add("above_floor_s", whole - floor)
        for name, command in READING.items():
            reading = command_seconds([*LFBD, *(a.format(run=out) for a in command)])
            figures.add(f"{name}_s", reading)
            figures.add(f"{name}_above_floor_s", reading - floor)
        figures.add("help_s", command_seconds([*LFBD, "--help"]))
        figures.add("plugins_s", command_seconds([*LFBD, "plugins"]))
        child = subprocess.run(
            [sys.executable, "-c", CHILD, str(tmp / f"child{i}"), *overrides],
            check=True,
            capture_output=True,
            text=True,
        )
        for key, value in json.loads(child.stdout.strip().splitlines()[-1]).items():
            figures.add(key, value)
    return figures


def main() -> None:
    parser = arguments(
        __doc__,
        quick="one repeat of a 2000-evaluation run, no warm-up run: the same commands",
        repeats=5,
    )
    parser.add_argument(
        "--without-torch",
        action="store_true",
        help="run the commands as if torch were not installed",
    )
    args = parser.parse_args()
    overrides = ["evaluations=2000", "initial_samples=1000"] if args.quick else []
    repeats = 1 if args.quick else args.repeats
    with tempfile.TemporaryDirectory() as tmp:
        if args.without_torch:
            _hide_torch(Path(tmp) / "without-torch")
        figures = _measure(repeats, overrides, Path(tmp), warm=not args.quick)
    medians, spread = figures.medians(), figures.spread()
    torch = importlib.util.find_spec("torch") is not None and not args.without_torch
    print_table(
        [f"figure (median of {repeats})", "seconds", "min-max", "target"],
        [
            (
                key,
                f"{medians[key]:.2f}",
                "{:.2f}-{:.2f}".format(*spread[key]),
                f"<= {TARGETS[key]}" if key in TARGETS else "",
            )
            for key in SHOWN
            if key in medians
        ],
    )
    print_json(
        {
            "median": medians,
            "min_max": spread,
            "quick": args.quick,
            "torch": torch,
            "cpus": os.cpu_count(),
        }
    )


if __name__ == "__main__":
    main()
