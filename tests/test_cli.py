"""The command line: outputs and exit codes."""

import json
import subprocess
import sys

import numpy as np
import pytest

from lfbd.cli import main


def test_plugins_lists_names_with_distribution(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "gmm-topm" in out and "hashed" in out and "lfbd 0.1.0" in out


def test_experiments_lists_short_names(capsys):
    assert main(["experiments"]) == 0
    assert "planning-multimodal" in capsys.readouterr().out


def test_run_writes_a_run_folder(tmp_path, capsys):
    code = main(
        [
            "run",
            "planning-lower",
            "--set",
            "evaluations=1500",
            "--set",
            "initial_samples=500",
            "--set",
            "batch_size=500",
            "--seed",
            "3",
            "--out",
            str(tmp_path / "r"),
            "--no-progress",
        ]
    )
    assert code == 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["seed"] == 3 and summary["evaluations"] == 1500


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "planning-multimodal", "--set", "encoder.m=30"], "m=30 exceeds"),
        (["run", "planning-multimodal", "--set", "evaluatons=3"], "evaluatons"),
        (["run", "no-such-experiment"], "neither a YAML file"),
        (["run", "planning-multimodal", "--set", "archive.name=grid"], "GiB"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, capsys, tmp_path):
    assert main([*args, "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.startswith("lfbd: error:")
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_console_script_is_installed():
    result = subprocess.run(
        [sys.executable, "-m", "lfbd.cli", "plugins"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0 and "planning" in result.stdout


def test_render_of_an_environment_without_frames_exits_2(tmp_path, capsys):
    out = tmp_path / "r"
    assert (
        main(
            [
                "run",
                "planning-lower",
                "--set",
                "evaluations=1000",
                "--set",
                "initial_samples=1000",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert main(["render", str(out)]) == 2
    assert "cannot render frames" in capsys.readouterr().err
    assert main(["render", str(out), "--elite", "100000"]) == 2
    assert "out of range" in capsys.readouterr().err
    assert main(["render", str(tmp_path / "nothing")]) == 2
    assert "not an lfbd run folder" in capsys.readouterr().err


def test_plugins_marks_missing_dependencies(capsys, monkeypatch):
    from lfbd import plugins

    real = plugins._installed
    monkeypatch.setattr(
        plugins, "_installed", lambda name: name != "ray" and real(name)
    )
    assert main(["plugins"]) == 0
    line = next(
        line for line in capsys.readouterr().out.splitlines() if " ray " in line
    )
    assert "[missing: ray (pip install 'lfbd[ray]')]" in line


def test_experiments_mark_a_missing_environment_plugin(capsys, monkeypatch):
    from lfbd import plugins

    real = plugins.available

    def without_highway(kind):
        names = real(kind)
        return {k: v for k, v in names.items() if k != "highway"}

    monkeypatch.setattr(plugins, "available", without_highway)
    assert main(["experiments"]) == 0
    out = capsys.readouterr().out.splitlines()
    highway = next(line for line in out if line.startswith("highway-multimodal "))
    assert (
        "[needs environment 'highway': pip install -e plugins/lfbd-highway]" in highway
    )
    planning = next(line for line in out if line.startswith("planning-multimodal "))
    assert "needs" not in planning


def test_an_unknown_environment_of_a_shipped_plugin_suggests_installing_it(
    monkeypatch,
):
    from lfbd import plugins

    monkeypatch.setattr(plugins, "_entry_points", lambda kind: {})
    with pytest.raises(
        plugins.PluginError, match="pip install -e plugins/lfbd-highway"
    ):
        plugins.load("environments", "highway")


def test_render_by_archive_index(tmp_path, capsys):
    out = tmp_path / "r"
    args = ["--set", "evaluations=1000", "--set", "initial_samples=1000"]
    assert (
        main(["run", "planning-lower", *args, "--out", str(out), "--no-progress"]) == 0
    )
    assert main(["render", str(out), "--index", "-5"]) == 2
    assert "no elite has archive index -5" in capsys.readouterr().err


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A small planning run folder (2000 evaluations, no plots)."""
    run_dir = tmp_path_factory.mktemp("export") / "run"
    overrides = ["evaluations=2000", "initial_samples=1000", "plots=false"]
    argv = ["run", "planning-multimodal", "--no-progress", "--out", str(run_dir)]
    for override in overrides:
        argv += ["--set", override]
    assert main(argv) == 0
    return run_dir


def test_export_writes_the_archive_as_a_dataset(small_run, tmp_path):
    import lfbd
    from lfbd.export import load_dataset

    out = tmp_path / "valid.npz"
    assert main(["export", str(small_run), "--valid-only", "--out", str(out)]) == 0
    trajectories, fields = load_dataset(out)
    run = lfbd.load_run(small_run)
    valid = run.archive.data("valid").astype(bool)
    assert len(trajectories) == valid.sum() == len(fields["code"])
    assert fields["valid"].all() and fields["header"]["valid_only"]
    np.testing.assert_array_equal(run.encoder.encode(trajectories), fields["code"])


def test_export_refuses_a_folder_that_is_no_run(tmp_path, capsys):
    assert main(["export", str(tmp_path)]) == 2
    assert "not an lfbd run folder" in capsys.readouterr().err


def test_export_to_minari_loads_with_minari(small_run, tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    from lfbd.export import load_dataset

    npz, datasets = tmp_path / "all.npz", tmp_path / "minari"
    assert main(["export", str(small_run), "--out", str(npz)]) == 0
    argv = ["export", str(small_run), "--format", "minari", "--out", str(datasets)]
    assert main(argv) == 0
    trajectories, fields = load_dataset(npz)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(datasets))
    dataset = minari.load_dataset("lfbd/planning-multimodal/archive-v0")
    episodes = list(dataset.iterate_episodes())
    assert len(episodes) == len(trajectories)
    for k in (0, len(episodes) - 1):
        np.testing.assert_allclose(episodes[k].observations, trajectories[k])
        assert episodes[k].rewards.sum() == pytest.approx(fields["reward"][k])
        assert episodes[k].terminations[-1] == fields["valid"][k]
        np.testing.assert_allclose(episodes[k].infos["code"][0], fields["code"][k])
    # A second export into the same folder is refused, not merged.
    assert main(argv) == 2
