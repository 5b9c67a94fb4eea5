"""``lfbd ablate --parallel``: its workers never outlive the driver. SIGTERM stops
the runs in flight at a checkpoint (exit 143), and the same command goes on from
there; a driver killed outright takes its workers with it (Linux)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [
    pytest.mark.slow,
    # Timing-sensitive (signals at a moment of a run): one worker runs them in turn.
    pytest.mark.xdist_group("signals"),
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc, prctl"),
]

SWEEP = """\
name: long
base: planning-lower
seeds: [0, 1]
set: {evaluations: 3000000, batch_size: 500, checkpoint: {every_iterations: 5}}
cells: [{label: a}]
"""


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier}
        found |= frontier
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


def _start(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    out = tmp_path / "out"
    sweep = str(tmp_path / "sweep.yaml")
    command = ["ablate", sweep, "--out", str(out), "--parallel", "2"]
    driver = subprocess.Popen(
        [sys.executable, "-m", "lfbd.cli", *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # no Ctrl-C of the test's group reaches it
    )
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:  # both runs have begun their search
        runs = [out / "runs" / "a" / f"seed{seed}" for seed in (0, 1)]
        if all(any(run.glob("checkpoints/*.pkl")) for run in runs):
            break
        assert driver.poll() is None, driver.communicate()
        time.sleep(0.5)
    else:
        driver.kill()
        pytest.fail("the runs never reached their first checkpoint")
    return driver, out


def _wait_gone(pids: set[int], timeout: float) -> set[int]:
    deadline = time.monotonic() + timeout
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    return _alive(pids)


def test_sigterm_checkpoints_the_runs_and_ends_every_worker(tmp_path):
    driver, out = _start(tmp_path)
    workers = _descendants(driver.pid)
    assert len(workers) >= 2  # the two pool workers (and the resource tracker)
    driver.send_signal(signal.SIGTERM)
    _, err = driver.communicate(timeout=180)
    assert driver.returncode == 143, err
    assert "Interrupted: 0 of the 2 runs to do finished" in err, err
    assert "lfbd ablate command again" in err and "Traceback" not in err, err
    assert not _wait_gone(workers, 30)  # no worker, no tracker left running
    for seed in (0, 1):  # each run stopped at a checkpoint, to be resumed
        folder = out / "runs" / "a" / f"seed{seed}"
        assert list((folder / "checkpoints").glob("*.pkl")), folder


def test_a_killed_driver_takes_its_workers_with_it(tmp_path):
    driver, _ = _start(tmp_path)
    workers = _descendants(driver.pid)
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait(timeout=30)
    assert not _wait_gone(workers, 60)  # each run in flight checkpointed, then gone
    driver.communicate(timeout=30)  # the workers held its output pipes
