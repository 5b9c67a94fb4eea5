"""Every benchmark runs in its quick mode and prints its result line, so none can rot.

Each script under ``benchmarks/`` and ``plugins/*/benchmarks/`` takes ``--quick``
(seconds, the same code path and output format as the full run) and ends its output
with one JSON line holding its figures. Scripts whose name starts with ``_`` are
helpers, not benchmarks.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(
    path
    for folder in [ROOT / "benchmarks", *ROOT.glob("plugins/*/benchmarks")]
    for path in folder.glob("*.py")
    if not path.name.startswith("_")
)


def test_every_benchmark_folder_is_found():
    core = [p for p in SCRIPTS if p.parent == ROOT / "benchmarks"]
    assert len(core) >= 8
    plugins = {p.parent.parent.name for p in SCRIPTS if p not in core}
    assert plugins == {"lfbd-highway", "lfbd-vae", "lfbd-franka"}


@pytest.mark.slow
@pytest.mark.parametrize(
    "script", SCRIPTS, ids=[str(p.relative_to(ROOT)) for p in SCRIPTS]
)
def test_benchmark_runs_quick_and_prints_its_figures(script: Path, tmp_path: Path):
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    done = subprocess.run(
        [sys.executable, str(script), "--quick"],
        cwd=tmp_path,  # nothing is written into the checkout
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.strip().splitlines()
    assert lines, f"{script.name} printed nothing"
    figures = json.loads(lines[-1])
    assert isinstance(figures, dict | list) and figures, lines[-1]
    assert len(lines) > 1, "the result line comes after a human-readable table"
