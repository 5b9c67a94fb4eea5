"""Checkpoint / resume: SIGKILL, SIGINT, corrupt checkpoints."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import lfbd
from lfbd.store._checkpoints import (
    CheckpointError,
    CheckpointSignatureError,
    countersign,
    latest_checkpoint,
    list_checkpoints,
    signed_by_you,
    write_checkpoint,
)
from tests.helpers import assert_same_archive

#: 25 iterations after the initial samples, each batch slowed to 0.05 s (a slow
#: simulator) so that a signal or kill lands while the run goes on, not after it.
BUDGET = [
    "evaluations=30000",
    "initial_samples=5000",
    "batch_size=1000",
    "plots=false",
    'environment={name: "tests.helpers:SlowPlanningEnvironment", delay_s: 0.05}',
]
LFBD = os.path.join(os.path.dirname(sys.executable), "lfbd")
REPOSITORY = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def uninterrupted():
    return lfbd.run(
        "planning-multimodal",
        overrides=BUDGET,
        progress=False,
        save=False,
        allow_import_targets=True,
    )


def start(out: Path, every: int = 3) -> subprocess.Popen:
    """``lfbd run`` in its own process (what a signal or a kill is sent to)."""
    return subprocess.Popen(
        [
            LFBD,
            "run",
            "planning-multimodal",
            *[f"--set={o}" for o in BUDGET],
            f"--set=checkpoint.every_iterations={every}",
            "--allow-import-targets",
            "--out",
            str(out),
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPOSITORY)},  # tests.helpers
    )


def wait_for_checkpoint(out: Path, process: subprocess.Popen, timeout=60.0) -> None:
    deadline = time.monotonic() + timeout
    while not list_checkpoints(out / "checkpoints"):
        assert process.poll() is None, process.communicate()[1][-2000:]
        assert time.monotonic() < deadline, "no checkpoint appeared"
        time.sleep(0.005)


@pytest.mark.slow
@pytest.mark.xdist_group("signals")
def test_sigkill_then_resume_equals_the_uninterrupted_run(
    tmp_path, uninterrupted, capsys
):
    from lfbd.cli._main import main

    out = tmp_path / "run"
    process = start(out)
    wait_for_checkpoint(out, process)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    assert process.returncode == -signal.SIGKILL
    assert not (out / "summary.json").exists()
    # The resume has no process to test: it runs here.
    argv = ["run", "--resume", str(out), "--no-progress", "--allow-import-targets"]
    assert main(argv) == 0
    assert "resuming planning-multimodal" in capsys.readouterr().err
    assert_same_archive(uninterrupted, lfbd.load_run(out, allow_import_targets=True))
    summary = lfbd.load_run(out, allow_import_targets=True).summary
    assert summary["evaluations"] == 30_000


@pytest.mark.slow
@pytest.mark.xdist_group("signals")
@pytest.mark.parametrize(
    ("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)]
)
def test_a_signal_checkpoints_exits_and_resumes(tmp_path, uninterrupted, signum, code):
    """Ctrl-C and SIGTERM (a scheduler's or kill's) alike: the batch in flight ends,
    a checkpoint is written, exit 128 + signal."""
    out = tmp_path / "run"
    process = start(out, every=1000)  # no periodic checkpoint: only the one of Ctrl-C
    deadline = time.monotonic() + 60
    while not (out / "config.yaml").exists():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    time.sleep(0.5)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == code, stderr[-2000:]
    assert "resume with: lfbd run --resume" in stderr
    assert "Traceback" not in stderr
    summary = lfbd.load_run(out, allow_import_targets=True).summary
    assert summary["completed"] is False and summary["evaluations"] < 30_000
    assert len(list_checkpoints(out / "checkpoints")) == 1
    result = lfbd._runner.resume(out, progress=False, allow_import_targets=True)
    assert result.summary["completed"] is True
    assert_same_archive(uninterrupted, result)


def test_a_truncated_checkpoint_falls_back_to_the_previous_one(
    tmp_path, uninterrupted, capsys
):
    out = tmp_path / "run"
    lfbd.run(
        "planning-multimodal",
        overrides=[
            *BUDGET,
            "checkpoint.every_iterations=10",
            "checkpoint.keep_after_completion=true",
        ],
        out=out,
        progress=False,
        allow_import_targets=True,
    )
    newest, previous = list_checkpoints(out / "checkpoints")
    newest.write_bytes(newest.read_bytes()[:1000])
    result = lfbd._runner.resume(out, progress=False, allow_import_targets=True)
    err = capsys.readouterr().err
    assert f"{newest} is corrupt or truncated" in err
    assert f"resuming planning-multimodal from {previous.name}" in err
    assert_same_archive(uninterrupted, result)


def test_checkpoint_files(tmp_path):
    folder = tmp_path / "ck"
    for i in range(4):
        write_checkpoint(folder, i, {"i": i}, identity="abc", keep=2)
    assert [p.name for p in list_checkpoints(folder)] == [
        "checkpoint-0000003.pkl",
        "checkpoint-0000002.pkl",
    ]
    assert latest_checkpoint(folder)[0] == {"i": 3}
    assert latest_checkpoint(folder, identity="abc")[0] == {"i": 3}
    for path in list_checkpoints(folder):
        path.write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match=r"No checkpoint in .* is intact"):
        latest_checkpoint(folder, warn=lambda _: None)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        latest_checkpoint(tmp_path / "none")


def test_a_checkpoint_from_another_machine_is_countersigned(tmp_path, monkeypatch):
    mine = write_checkpoint(tmp_path / "mine", 1, {"i": 1}, identity="abc")
    monkeypatch.setenv("LFBD_CONFIG_DIR", str(tmp_path / "elsewhere"))
    theirs = write_checkpoint(tmp_path / "theirs", 1, {"i": 1}, identity="abc")
    assert signed_by_you(theirs, identity="abc")  # there, by its own key
    monkeypatch.undo()
    assert signed_by_you(mine, identity="abc") and not signed_by_you(mine, "xyz")
    assert not signed_by_you(theirs)
    with pytest.raises(CheckpointSignatureError):
        latest_checkpoint(tmp_path / "theirs")
    theirs.write_bytes(countersign(theirs.read_bytes(), "theirs"))
    assert signed_by_you(theirs, identity="abc")
    assert latest_checkpoint(tmp_path / "theirs")[0] == {"i": 1}
    damaged = theirs.read_bytes()[:-3] + b"xyz"
    with pytest.raises(CheckpointError, match="theirs is corrupt"):
        countersign(damaged, "theirs")


def test_stray_files_are_ignored_with_a_warning(tmp_path):
    folder = tmp_path / "ck"
    write_checkpoint(folder, 228, {"i": 1}, identity="abc")
    (folder / "checkpoint-0000228-old.pkl").write_bytes(b"x")
    (folder / "notes.txt").write_text("mine")
    warnings = []
    state, path = latest_checkpoint(folder, warn=warnings.append)
    assert state == {"i": 1} and path.name == "checkpoint-0000228.pkl"
    assert len(warnings) == 2 and all("ignoring" in w for w in warnings)


def test_a_checkpoint_of_another_config_is_refused(tmp_path):
    folder = tmp_path / "ck"
    write_checkpoint(folder, 9, {"i": 9}, identity="other")
    write_checkpoint(folder, 3, {"i": 3}, identity="mine")
    warnings = []
    state, _ = latest_checkpoint(folder, identity="mine", warn=warnings.append)
    assert state == {"i": 3}
    assert "belongs to another run's config" in warnings[0]
    with pytest.raises(CheckpointError, match="belongs to this run's config"):
        latest_checkpoint(folder, identity="third", warn=lambda _: None)


def test_resume_errors_exit_2(tmp_path, capsys):
    from lfbd.cli._main import main

    assert main(["run", "--resume", str(tmp_path)]) == 2
    assert "no config.yaml" in capsys.readouterr().err
    config = lfbd.load_config("planning-upper")
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config.to_dict()))
    assert main(["run", "--resume", str(tmp_path)]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err
    assert main(["run", "planning-upper", "--resume", str(tmp_path)]) == 2
    assert "--resume continues a run" in capsys.readouterr().err


def test_checkpoint_schedule():
    from lfbd.callbacks import Checkpointer

    assert not Checkpointer().due(10, 1e9)
    by_count = Checkpointer(every_iterations=5)
    assert [i for i in range(1, 16) if by_count.due(i, 0.0)] == [5, 10, 15]
    by_time = Checkpointer(every_seconds=30)
    assert not by_time.due(7, 29.9) and by_time.due(7, 30.0)
    both = Checkpointer(every_iterations=100, every_seconds=30)
    assert both.due(7, 31.0) and both.due(100, 0.0)


def test_a_header_that_is_not_ascii_is_named_and_skipped(tmp_path):
    folder = tmp_path / "ck"
    for i in range(2):
        write_checkpoint(folder, i, {"i": i}, identity="abc", keep=2)
    newest = list_checkpoints(folder)[0]
    raw = newest.read_bytes()
    line, _, payload = raw.partition(b"\n")
    newest.write_bytes(line[:-4] + b"\xff\xfe\xfd\xfc" + b"\n" + payload)
    warnings: list[str] = []
    state, _ = latest_checkpoint(folder, identity="abc", warn=warnings.append)
    assert state == {"i": 0}
    assert any(str(newest) in w and "not ASCII" in w for w in warnings)
