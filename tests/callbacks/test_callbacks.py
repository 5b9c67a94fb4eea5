"""Callbacks: records per iteration, stopping, the built-ins, TensorBoard."""

from __future__ import annotations

import pytest

import lfbd
from lfbd.callbacks import Callback
from lfbd.registry import _plugins as plugins

SMALL = ["evaluations=2000", "initial_samples=1000", "batch_size=500"]


class Recorder(Callback):
    """A third-party callback: remembers what it was told; may stop the run."""

    def __init__(self, *, stop_after: int | None = None) -> None:
        self.stop_after = stop_after
        self.events: list[tuple[str, int]] = []

    def on_run_start(self, run):
        self.events.append(("start", run.state.evaluations))

    def on_iteration(self, run, record):
        self.events.append(("iteration", record["evaluations"]))
        seen = sum(kind == "iteration" for kind, _ in self.events)  # this session's
        if self.stop_after is not None and seen >= self.stop_after:
            run.stop_requested = True

    def on_run_end(self, run):
        self.events.append(("end", int(run.interrupted)))


@pytest.fixture
def recorders():
    """Registers ``recorder`` for the test; yields the instances the runs build."""
    instances = []

    def factory(**config_kwargs):
        instances.append(Recorder(**config_kwargs))
        return instances[-1]

    plugins.register("callbacks", "recorder", factory, overwrite=True)
    yield instances
    plugins.unregister("callbacks", "recorder")


def test_a_callback_from_the_config_sees_every_record(tmp_path, recorders):
    result = lfbd.run(
        "planning-lower",
        overrides=[*SMALL, "callbacks=[{name: recorder}]"],
        out=tmp_path / "r",
        progress=False,
    )
    (recorder,) = recorders
    assert recorder.events[0] == ("start", 0)
    assert recorder.events[-1] == ("end", 0)
    iterations = [e for kind, e in recorder.events if kind == "iteration"]
    assert iterations == list(result.metrics["evaluations"]) == [500, 1000, 1500, 2000]


def test_a_callback_can_stop_the_search_and_it_is_checkpointed(tmp_path, recorders):
    overrides = [
        *SMALL,
        "callbacks=[{name: recorder, stop_after: 2}]",
        "checkpoint.every_iterations=100",
    ]
    with pytest.raises(lfbd._runner.RunInterrupted) as stopped:
        lfbd.run(
            "planning-lower", overrides=overrides, out=tmp_path / "r", progress=False
        )
    result = stopped.value
    assert result is not None and "lfbd run --resume" in str(result)
    assert recorders[0].events[-1] == ("end", 1)
    summary = lfbd.load_run(tmp_path / "r").summary
    assert summary["completed"] is False and summary["evaluations"] == 1000
    assert len(list((tmp_path / "r" / "checkpoints").glob("checkpoint-*.pkl"))) == 1
    resumed = lfbd._runner.resume(tmp_path / "r", progress=False)  # 2 more: done
    assert (
        resumed.summary["completed"] is True and resumed.summary["evaluations"] == 2000
    )


def test_callbacks_are_listed_and_validated(capsys):
    from lfbd.cli._main import main

    assert {"progress", "metrics-csv", "checkpoint", "tensorboard"} <= set(
        plugins.available("callbacks")
    )
    assert (
        main(["run", "planning-lower", "--set", "callbacks=[{name: tensorbord}]"]) == 2
    )
    assert "Did you mean 'tensorboard'" in capsys.readouterr().err
    assert (
        main(["run", "planning-lower", "--set", "callbacks=[{name: progress, x: 1}]"])
        == 2
    )
    assert (
        "callbacks.0.x is not a parameter of callback 'progress'"
        in capsys.readouterr().err
    )


def test_tensorboard_logs_scalars_and_the_trajectory_figure(tmp_path):
    lfbd.run(
        "planning-lower",
        overrides=[
            *SMALL,
            "callbacks=[{name: tensorboard, log_dir: tb}]",
        ],
        out=tmp_path / "r",
        progress=False,
    )
    (events,) = (tmp_path / "r" / "tb").glob("events.out.tfevents.*")
    raw = events.read_bytes()
    for tag in (
        b"archive/archive_size",
        b"archive/valid_elites",
        b"archive/qd_score",
        b"archive/coverage",
        b"archive/best_reward",
        b"trajectories",
    ):
        assert tag in raw, tag
    assert b"\x89PNG" in raw  # the figure, as an image summary


def test_a_stopped_run_without_a_checkpoint_schedule_can_still_resume(
    tmp_path, recorders
):
    overrides = [*SMALL, "callbacks=[{name: recorder, stop_after: 3}]"]
    with pytest.raises(lfbd._runner.RunInterrupted):
        lfbd.run(
            "planning-lower", overrides=overrides, out=tmp_path / "r", progress=False
        )
    assert len(list((tmp_path / "r" / "checkpoints").glob("checkpoint-*.pkl"))) == 1
    resumed = lfbd._runner.resume(tmp_path / "r", progress=False)
    assert resumed.summary["completed"] is True


@pytest.mark.parametrize("log_dir", ["/tmp/elsewhere", "../outside", "a/../../b", ""])
def test_a_tensorboard_log_dir_stays_inside_the_run_folder(log_dir):
    from lfbd.callbacks import TensorBoardLogger

    with pytest.raises(ValueError, match="relative path inside the run folder"):
        TensorBoardLogger(log_dir=log_dir)
