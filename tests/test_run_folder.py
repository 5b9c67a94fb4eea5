"""Run folders are never silently overwritten, mixed or lost."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import lfbd
from lfbd.cli._main import main
from lfbd.store import NotARunFolderError, SummaryFileError
from lfbd.store._run_folder import RunFolder, RunFolderBusyError, RunFolderError
from tests.helpers import copy_run

SMALL = ["evaluations=1500", "initial_samples=1000", "batch_size=500"]
CLI_SMALL = [a for o in SMALL for a in ("--set", o)] + ["--no-progress"]
LFBD = os.path.join(os.path.dirname(sys.executable), "lfbd")


def small_run(out: Path, *extra: str, experiment="planning-lower", **kwargs):
    return lfbd.run(
        experiment, overrides=[*SMALL, *extra], out=out, progress=False, **kwargs
    )


def test_a_finished_run_is_not_overwritten(finished_run, tmp_path, capsys):
    out = copy_run(finished_run, tmp_path / "run")
    before = (out / "archive.npz").read_bytes()
    code = main(["run", "planning-upper", *CLI_SMALL, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert f"Run folder '{out}' already holds a finished run" in err
    assert "--overwrite" in err and "(--out DIR; out= in Python)" in err
    assert (out / "archive.npz").read_bytes() == before


def test_from_python_the_refusal_names_the_python_arguments(finished_run):
    out = finished_run  # refused before anything is written
    with pytest.raises(RunFolderError, match=r"overwrite=True in Python"):
        small_run(out)


def test_overwrite_empties_the_folder_first(finished_run, tmp_path):
    out = copy_run(finished_run, tmp_path / "run")
    (out / "search").mkdir()
    (out / "search" / "old.csv").write_text("stale")
    (out / "stale.txt").write_text("{}")
    result = small_run(out, experiment="planning-upper", overwrite=True)
    assert not (out / "search").exists() and not (out / "stale.txt").exists()
    # The new run's own analysis, not the old one's.
    analysis = json.loads((out / "analysis.json").read_text())
    assert analysis == result.summary["analysis"]
    assert lfbd.load_run(out).config.name == "planning-upper"
    assert result.summary["completed"] is True


def test_a_users_own_files_are_never_emptied(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.json").write_text('{"mine": true}')
    (out / "metrics.csv").write_text("a,b\n1,2\n")
    with pytest.raises(RunFolderError, match="already holds files"):
        small_run(out)
    with pytest.raises(RunFolderError, match="lfbd did not write"):
        small_run(out, overwrite=True)
    assert json.loads((out / "summary.json").read_text()) == {"mine": True}


def test_an_unfinished_run_points_to_resume(tmp_path):
    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    (out / "config.yaml").write_text("name: x\n")
    (out / "checkpoints" / "checkpoint-0000003.pkl").write_bytes(b"x")
    with pytest.raises(
        RunFolderError, match=f"continue it \\(--resume {out}; lfbd.resume"
    ):
        small_run(out)


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("file", "is a file, not a folder"),
        ("/dev/null", "is a file, not a folder"),
        ("file/below", "Cannot create run folder"),
        ("/proc/lfbd-run", "Cannot create run folder"),
    ],
)
def test_an_unusable_out_is_refused_before_the_fit(tmp_path, capsys, out, message):
    (tmp_path / "file").write_text("x")
    target = out if out.startswith("/") else str(tmp_path / out)
    assert main(["run", "planning-lower", *CLI_SMALL, "--out", target]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_second_run_into_a_held_folder_fails_naming_the_holder(tmp_path):
    out = tmp_path / "run"
    holder = RunFolder.create(out)
    try:
        with pytest.raises(RunFolderBusyError, match=rf"PID {os.getpid()}"):
            small_run(out)
        with pytest.raises(RunFolderBusyError, match="in use by another lfbd run"):
            RunFolder.create(out)
    finally:
        holder.release()
    small_run(out)  # free again: the run goes ahead


@pytest.mark.slow
def test_concurrent_runs_never_mix_one_folder(tmp_path):
    out = tmp_path / "run"
    processes = [
        subprocess.Popen(
            [LFBD, "run", name, *[f"--set={o}" for o in SMALL], *("--out", str(out))],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("planning-upper", "planning-lower")
    ]
    results = [(p.wait(timeout=300), p.communicate()[1]) for p in processes]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    loser = next(err for code, err in results if code == 2)
    assert "in use by another lfbd run" in loser or "already holds" in loser
    run = lfbd.load_run(out)
    assert run.summary["name"] == run.config.name  # archive, summary, config agree
    assert len(run.archive) == run.summary["total_solutions"]


def test_checkpoints_go_when_a_run_completes_unless_kept(tmp_path, capsys):
    gone = small_run(tmp_path / "a", "checkpoint.every_iterations=1")
    assert not (gone.path / "checkpoints").exists()
    assert main(["run", "--resume", str(gone.path)]) == 2
    assert "is complete; there is nothing to resume" in capsys.readouterr().err
    kept = small_run(
        tmp_path / "b",
        "checkpoint.every_iterations=1",
        "checkpoint.keep_after_completion=true",
    )
    assert len(list((kept.path / "checkpoints").glob("checkpoint-*.pkl"))) == 2


def test_resume_uses_the_folders_own_demos_and_refuses_another_config(
    tmp_path, monkeypatch
):
    demos = tmp_path / "demos.npz"
    source = lfbd.envs.make("planning", demos="upper").demos()
    import numpy as np

    np.savez(demos, **{f"d{i}": d for i, d in enumerate(source)})
    out = tmp_path / "run"
    monkeypatch.chdir(tmp_path)
    args = [
        "run",
        "planning-upper",
        "--set=evaluations=3000",
        "--set=initial_samples=1000",
        "--set=batch_size=500",
        "--set=demos.path=demos.npz",  # relative to this directory
        "--set=checkpoint.every_iterations=1",
        "--set=checkpoint.keep_after_completion=true",
        "--out",
        str(out),
        "--no-progress",
    ]
    assert main(args) == 0
    finished = lfbd.load_run(out)
    # Back to an unfinished state: drop the outputs, keep an early checkpoint.
    for name in ("summary.json", "archive.npz"):
        (out / name).unlink()
    checkpoints = sorted((out / "checkpoints").glob("checkpoint-*.pkl"))
    for late in checkpoints[1:]:
        late.unlink()
    demos.unlink()  # the original demo file is gone
    monkeypatch.chdir(tmp_path.parent)  # and we resume from elsewhere
    resumed = lfbd._runner.resume(out, progress=False)
    assert resumed.summary["completed"] is True
    np.testing.assert_array_equal(
        resumed.archive.data("objective"), finished.archive.data("objective")
    )
    # A config.yaml edited after the checkpoint was written is not resumed from it.
    text = (out / "config.yaml").read_text().replace("seed: 0", "seed: 5")
    (out / "config.yaml").write_text(text)
    with pytest.raises(
        lfbd.store._checkpoints.CheckpointError, match="this run's config"
    ):
        lfbd._runner.resume(out, progress=False)


@pytest.mark.parametrize("step", ["analysis", "plots"])
def test_ctrl_c_after_the_search_keeps_the_search(tmp_path, monkeypatch, capsys, step):
    import lfbd.views._analysis
    import lfbd.views._plots

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    module = lfbd.views._analysis if step == "analysis" else lfbd.views._plots
    monkeypatch.setattr(
        module, "analyse" if step == "analysis" else "plot_run", interrupted
    )
    out = tmp_path / "run"
    assert main(["run", "planning-lower", *CLI_SMALL, "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert f"Interrupted during the {step}; the search is complete and saved" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True and summary["evaluations"] == 1500
    assert step in summary["pending"]
    run = lfbd.load_run(out)
    assert len(run.archive) == summary["total_solutions"]
    monkeypatch.undo()
    assert f"Finish with: lfbd run --resume {out}" in err
    assert main(["run", "--resume", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pending"] == [] and "analysis" in summary
    assert (out / "trajectories.png").is_file()


def test_ctrl_c_during_the_fit_saves_nothing_and_leaves_no_folder(
    tmp_path, monkeypatch, capsys
):
    from lfbd.encoders import GMMTopMEncoder

    def interrupted(self, demos):
        raise KeyboardInterrupt

    monkeypatch.setattr(GMMTopMEncoder, "fit", interrupted)
    out = tmp_path / "run"
    assert main(["run", "planning-lower", *CLI_SMALL, "--out", str(out)]) == 130
    assert "nothing was computed yet" in capsys.readouterr().err
    assert not out.exists()


def test_the_trajectory_plot_says_how_many_elites_it_draws(
    finished_run, tmp_path, monkeypatch
):
    import matplotlib.axes

    from lfbd.views import _plots as plots

    titles = []
    original = matplotlib.axes.Axes.set_title
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "set_title",
        lambda self, text, *a, **k: (
            titles.append(text) or original(self, text, *a, **k)
        ),
    )
    run = lfbd.load_run(finished_run)  # read only: the figures go to tmp_path
    valid = int(run.archive.data("valid").sum())
    plots.plot_trajectories(run, tmp_path / "all.png")
    assert f"B. all {valid} valid elites" in titles
    monkeypatch.setattr(plots, "MAX_TRAJECTORIES", 5)
    plots.plot_trajectories(run, tmp_path / "some.png")
    assert f"B. 5 of {valid} valid elites (random subset)" in titles


def test_a_folder_that_is_not_a_run_is_an_lfbd_error_naming_what_is_missing(tmp_path):
    with pytest.raises(NotARunFolderError, match="does not exist") as missing:
        lfbd.load_run(tmp_path / "nowhere")
    assert isinstance(missing.value, lfbd.LfbdError)
    assert isinstance(missing.value, FileNotFoundError)  # the built-in base is kept
    (tmp_path / "a-file").write_text("x")
    with pytest.raises(NotARunFolderError, match="is a file, not a run folder"):
        lfbd.load_run(tmp_path / "a-file")
    with pytest.raises(lfbd.LfbdError, match=r"no config\.yaml"):
        lfbd.load_run(tmp_path)


@pytest.mark.parametrize(
    "field",
    [{"pending": 5}, {"pending": [1]}, {"completed": "yes"}, {"analysis": "x"}],
    ids=["pending-int", "pending-ints", "completed-str", "analysis-str"],
)
def test_a_summary_field_of_the_wrong_type_is_one_sentence(
    finished_run, tmp_path, capsys, field
):
    run = copy_run(finished_run, tmp_path / "run")
    summary = json.loads((run / "summary.json").read_text())
    (run / "summary.json").write_text(json.dumps({**summary, **field}))
    (key,) = field
    assert main(["run", "--resume", str(run)]) == 2
    err = capsys.readouterr().err
    assert "summary.json" in err and f"{key} = " in err and "Traceback" not in err
    with pytest.raises(SummaryFileError, match=key):
        lfbd.load_run(run)
