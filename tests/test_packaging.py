"""The wheel: every package of lfbd is in it, and so are the core's experiments, which
live in the repository's top-level experiments/ and ship as lfbd.experiments."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parents[1]
PIP = [sys.executable, "-m", "pip"]


def test_the_wheel_lists_every_package():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
            "packages"
        ]
    )
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for init in (ROOT / "lfbd").rglob("__init__.py")
    }
    assert listed == found | {"lfbd.experiments"}


@pytest.mark.slow
def test_an_experiment_runs_from_the_installed_wheel(tmp_path):
    # Built from a copy, so that no build/ or egg-info is left in the checkout.
    source = tmp_path / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        if (ROOT / name).is_file():
            shutil.copy(ROOT / name, source / name)
    for name in ("lfbd", "experiments"):
        shutil.copytree(
            ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__")
        )
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "--wheel-dir",
            str(tmp_path / "dist"),
            str(source),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = (tmp_path / "dist").glob("lfbd-*.whl")
    site = tmp_path / "site"
    subprocess.run(
        [*PIP, "install", "--quiet", "--no-deps", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
    )
    work = tmp_path / "elsewhere"  # no experiments/ folder, no source tree
    work.mkdir()
    script = (
        "import lfbd, sys\n"
        f"assert lfbd.__file__.startswith({str(site)!r}), lfbd.__file__\n"
        "from lfbd.cli._main import main\n"
        "sys.exit(main(['run', 'planning-multimodal', '--out', 'run', '--no-progress',"
        " '--set', 'evaluations=1000', '--set', 'initial_samples=500',"
        " '--set', 'batch_size=500', '--set', 'analysis=false']))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    done = subprocess.run(
        [sys.executable, "-c", script],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert (work / "run" / "summary.json").is_file()
    listing = subprocess.run(
        [
            sys.executable,
            "-c",
            "from lfbd.cli._main import main; main(['experiments'])",
        ],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert str(site / "lfbd" / "experiments" / "planning") in listing


def test_ci_runs_the_readme_s_test_command():
    """The README's second command ends in the pytest call that ``.ci/run`` makes
    (CI adds only ``--durations``), and the docs' home page gives the same one."""
    readme = (ROOT / "README.md").read_text()
    install_and_test = next(
        line
        for line in readme.splitlines()
        if line.startswith("python3 -m venv") and "pytest" in line
    )
    pytest_call = install_and_test[install_and_test.index("python -m pytest") :]
    ci = (ROOT / ".ci" / "run").read_text()
    (ci_call,) = [
        line for line in ci.splitlines() if line.startswith("python -m pytest")
    ]
    assert ci_call.replace(" --durations=15", "") == pytest_call
    assert install_and_test in (ROOT / "docs" / "index.md").read_text()
