"""The post-run steps lose nothing when they fail: a plugin raising after the search,
or the search's files failing to be written, leaves the search saved, the summary
naming what is pending, and ``lfbd run --resume RUN`` finishes the run."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lfbd
from lfbd.callbacks import Callback
from lfbd.cli._main import main
from lfbd.encoders import GMMTopMEncoder
from lfbd.errors import RunNotFinishedError
from lfbd.registry import _plugins as plugins
from lfbd.store._checkpoints import list_checkpoints
from lfbd.store._layout import RunLayout

_SETS = ["evaluations=1200", "batch_size=200", "initial_samples=200"]


class BrokenDistance(GMMTopMEncoder):
    """The built-in top-m encoder whose code distance raises while ``broken``: the
    analysis (which matches demonstrations to elites by code) fails after the
    search."""

    broken = True

    def distance(self, z_a: np.ndarray, z_b: np.ndarray) -> np.ndarray:
        if BrokenDistance.broken:
            raise RuntimeError("distance is not implemented yet")
        return super().distance(z_a, z_b)


@pytest.fixture
def broken_distance():
    BrokenDistance.broken = True
    plugins.register("encoders", "broken-distance", BrokenDistance)
    yield BrokenDistance
    plugins.unregister("encoders", "broken-distance")


def _run_cli(out, *sets: str) -> int:
    tokens = [t for key in [*_SETS, *sets] for t in ("--set", key)]
    return main(
        ["run", "planning-multimodal", "--out", str(out), "--no-progress", *tokens]
    )


def test_a_plugin_failing_after_the_search_loses_nothing(
    broken_distance, tmp_path, capsys
):
    out = tmp_path / "run"
    code = _run_cli(out, "encoder.name=broken-distance", "encoder.n_components=8")
    err = capsys.readouterr().err
    assert code == 1
    assert "The analysis failed (RuntimeError: distance is not implemented yet)" in err
    assert f"lfbd run --resume {out}" in err and "Traceback" not in err
    layout = RunLayout(out)
    summary = json.loads(layout.summary.read_text())
    assert summary["completed"] is True
    assert summary["pending"] == ["analysis", "plots"]
    assert summary["failed"]["step"] == "analysis"
    assert layout.archive.is_file() and layout.encoder_json.is_file()
    assert list_checkpoints(layout.checkpoints), "a signed checkpoint is kept"
    archive = layout.archive.read_bytes()

    broken_distance.broken = False  # the plugin is fixed
    assert main(["run", "--resume", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "finishing planning-multimodal: analysis, plots" in err
    summary = json.loads(layout.summary.read_text())
    assert summary["pending"] == [] and "failed" not in summary
    assert "analysis" in summary and layout.analysis.is_file()
    assert (out / "trajectories.png").is_file()
    assert layout.archive.read_bytes() == archive, "the search is not redone"
    assert not layout.checkpoints.exists()


def test_the_python_api_raises_an_lfbd_error_naming_the_step(broken_distance, tmp_path):
    overrides = [*_SETS, "encoder.name=broken-distance", "encoder.n_components=8"]
    with pytest.raises(lfbd.LfbdError) as error:
        lfbd.run("planning-multimodal", overrides, out=tmp_path / "run", progress=False)
    assert isinstance(error.value, RunNotFinishedError)
    assert error.value.step == "analysis"
    assert isinstance(error.value.__cause__, RuntimeError)


def test_outputs_that_cannot_be_written_stay_in_a_checkpoint(
    tmp_path, capsys, monkeypatch
):
    import lfbd._runner

    def disk_full(path, **outputs):
        raise OSError(28, "No space left on device")

    out = tmp_path / "run"
    with monkeypatch.context() as patch:
        patch.setattr(lfbd._runner, "write_search_outputs", disk_full)
        assert _run_cli(out) == 1
    err = capsys.readouterr().err
    assert "writing of the search's outputs failed" in err
    assert "No space left on device" in err and f"lfbd run --resume {out}" in err
    layout = RunLayout(out)
    assert not layout.summary.exists()
    assert list_checkpoints(layout.checkpoints)

    assert main(["run", "--resume", str(out), "--no-progress"]) == 0
    summary = json.loads(layout.summary.read_text())
    assert summary["completed"] is True and summary["pending"] == []
    assert summary["evaluations"] == 1200
    assert layout.archive.is_file() and layout.analysis.is_file()


class FailsAtTheEnd(Callback):
    """A callback whose last act raises (a tracker that lost its connection)."""

    def on_run_end(self, run) -> None:
        raise ConnectionError("the tracker went away")


def test_a_callback_failing_at_the_end_does_not_lose_the_search(tmp_path, capsys):
    out = tmp_path / "run"
    overrides = list(_SETS)
    result = lfbd.run(
        "planning-multimodal",
        overrides,
        out=out,
        progress=False,
        callbacks=[FailsAtTheEnd()],
    )
    err = capsys.readouterr().err
    assert "a callback failed at the end of the search" in err
    assert "FailsAtTheEnd: ConnectionError: the tracker went away" in err
    summary = json.loads(RunLayout(out).summary.read_text())
    assert summary["callback_errors"] == result.summary["callback_errors"]
    assert summary["pending"] == [] and RunLayout(out).archive.is_file()


def test_a_callback_that_cannot_start_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "run"
    # config.yaml is a file of the run folder: no folder can be made under it.
    code = _run_cli(out, "callbacks=[{name: tensorboard, log_dir: config.yaml/tb}]")
    err = capsys.readouterr().err
    assert code == 2
    assert "callback TensorBoardLogger could not start" in err
    assert "nothing was computed" in err and "Traceback" not in err
    assert not out.exists()
