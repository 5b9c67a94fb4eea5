"""The command line: outputs and exit codes."""

import json
import os
import sys

import numpy as np
import pytest

from lfbd.cli._main import main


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
    # A pointer to the figures and the next commands, not the summary itself.
    out = capsys.readouterr().out
    assert out.startswith(f"Run folder: {tmp_path / 'r'}  (")
    assert f"{summary['valid_solutions']:,} valid" in out
    assert "trajectories.png" in out and f"lfbd search {tmp_path / 'r'}" in out
    assert '"qd_score"' not in out and len(out.splitlines()) < 10


def test_run_json_prints_the_summary(tmp_path, capsys):
    args = ["evaluations=1000", "initial_samples=500", "batch_size=500"]
    sets = [part for a in args for part in ("--set", a)]
    out = tmp_path / "r"
    assert main(["run", "planning-lower", *sets, "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert (
        printed["total_solutions"]
        == json.loads((out / "summary.json").read_text())["total_solutions"]
    )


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


# runpy warns that lfbd.cli is imported already (by this module): harmless here.
@pytest.mark.filterwarnings("ignore:.*found in sys.modules:RuntimeWarning")
def test_console_script_is_installed(monkeypatch, capsys):
    """``lfbd`` (the console script) and ``python -m lfbd.cli`` run `main()` on the
    command line and exit with its code; checked here, without a process (what a
    process adds, an import from an installed wheel, is test_packaging's)."""
    import gc
    import importlib.metadata
    import runpy

    scripts = importlib.metadata.entry_points(group="console_scripts")
    assert [e.value for e in scripts if e.name == "lfbd"] == ["lfbd.cli:console_main"]
    assert os.path.isfile(os.path.join(os.path.dirname(sys.executable), "lfbd"))
    monkeypatch.setattr(sys, "argv", ["lfbd", "plugins"])
    try:
        with pytest.raises(SystemExit) as exited:
            runpy.run_module("lfbd.cli", run_name="__main__")
    finally:
        gc.unfreeze()  # console_main freezes the collector for a process's exit
    assert exited.value.code == 0 and "planning" in capsys.readouterr().out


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
    assert "does not exist" in capsys.readouterr().err


def test_plugins_marks_missing_dependencies(capsys, monkeypatch):
    from lfbd.registry import _plugins as plugins

    real = plugins._installed
    monkeypatch.setattr(
        plugins, "_installed", lambda name: name != "ray" and real(name)
    )
    assert main(["plugins"]) == 0
    line = next(
        line for line in capsys.readouterr().out.splitlines() if " ray " in line
    )
    assert "[missing: ray (pip install 'lfbd[ray]')]" in line


def _without(monkeypatch, *missing: str) -> None:
    """As if the shipped plugin packages ``missing`` (``"highway"``, ...) were not
    installed: neither their plugins nor their experiments are found."""
    from lfbd.config import _catalog as catalog
    from lfbd.registry import _plugins as plugins

    real = plugins._entry_points
    real_experiments = catalog._entry_points

    def entry_points(kind):
        return {k: v for k, v in real(kind).items() if k not in missing}

    monkeypatch.setattr(plugins, "_entry_points", entry_points)
    monkeypatch.setattr(
        catalog,
        "_entry_points",
        lambda: [p for p in real_experiments() if p.name not in missing],
    )


def _line(out: str, start: str) -> str:
    return next(line for line in out.splitlines() if line.strip().startswith(start))


def test_experiments_and_sweeps_name_their_source(capsys):
    assert main(["experiments"]) == 0
    out = capsys.readouterr().out
    assert " lfbd " in _line(out, "planning-multimodal ")
    assert " lfbd-highway " in _line(out, "highway-multimodal ")
    assert " lfbd-vae " in _line(out, "planning-multimodal-vae ")
    assert " lfbd-franka " in _line(out, "planning-franka-workspace ")
    sweeps = out[out.index("sweeps (lfbd ablate NAME):") :]
    assert " lfbd-highway " in _line(sweeps, "highway-encodings ")


def test_experiments_and_sweeps_are_marked_with_what_they_need(capsys, monkeypatch):
    _without(monkeypatch, "highway", "vae", "franka")
    assert main(["experiments"]) == 0
    out = capsys.readouterr().out
    experiments = out[: out.index("sweeps (lfbd ablate NAME):")]
    # A plugin's experiments go with it ...
    assert "highway-multimodal " not in experiments
    assert "planning-multimodal-vae " not in experiments
    assert "needs" not in _line(out, "planning-multimodal ")
    # ... and the core's sweep that names them says what it misses.
    sweeps = out[out.index("sweeps (lfbd ablate NAME):") :]
    assert "[needs experiment 'planning-multimodal-vae'" in _line(sweeps, "encodings ")
    assert "needs" not in _line(sweeps, "gmm-components ")


def test_a_config_naming_a_missing_plugin_is_marked(capsys, monkeypatch, tmp_path):
    _without(monkeypatch, "vae")
    mine = tmp_path / "experiments" / "mine"
    mine.mkdir(parents=True)
    (mine / "vae.yaml").write_text("base: planning-lower\nencoder: {name: vae}\n")
    monkeypatch.chdir(tmp_path)
    assert main(["experiments"]) == 0
    line = _line(capsys.readouterr().out, "mine-vae ")
    assert "./experiments" in line
    assert "[needs encoder 'vae']" in line


def test_dry_run_says_which_cells_cannot_run(capsys, monkeypatch, tmp_path):
    _without(monkeypatch, "vae")
    assert main(["ablate", "encodings", "--dry-run", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "(skipped: " in _line(out, "planning-lower-vae seed 0")
    assert "'planning-lower-vae'" in _line(out, "planning-lower-vae seed 0")
    # The sweep's `requires` names the package, not the closest experiment.
    assert "plugin package lfbd-vae, which is not installed" in out
    assert "pip install -e plugins/lfbd-vae" in out and "Did you mean" not in out
    assert _line(out, "planning-lower seed 0").endswith("(to run)")
    assert out.strip().endswith("27 runs, 18 to run")


def test_run_without_the_arm_plugin_names_the_experiment(capsys, monkeypatch):
    _without(monkeypatch, "franka")
    assert main(["run", "planning-franka-workspace", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "'planning-franka-workspace' is neither a YAML file nor a known" in err


def test_version(capsys):
    import lfbd

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"lfbd {lfbd.__version__}"


def test_an_unknown_run_option_suggests_the_override(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["run", "planning-multimodal", "--evals", "1000"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: --evals 1000" in err
    assert "--set evaluations=1000" in err


def test_an_empty_plugin_group_says_so(capsys, monkeypatch):
    from lfbd.registry import _plugins as plugins

    real = plugins.describe
    monkeypatch.setattr(
        plugins, "describe", lambda kind: [] if kind == "commands" else real(kind)
    )
    assert main(["plugins"]) == 0
    assert "commands: (none installed)" in capsys.readouterr().out


def test_an_unknown_environment_lists_the_installed_ones(monkeypatch):
    from lfbd.registry import _plugins as plugins

    monkeypatch.setattr(plugins, "_entry_points", lambda kind: {})
    with pytest.raises(plugins.PluginError, match="Unknown environment 'highway'"):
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
    from lfbd.views._export import load_dataset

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
    from lfbd.views._export import load_dataset

    npz, datasets = tmp_path / "all.npz", tmp_path / "minari"
    assert main(["export", str(small_run), "--out", str(npz)]) == 0
    argv = ["export", str(small_run), "--format", "minari", "--out", str(datasets)]
    assert main(argv) == 0
    trajectories, fields = load_dataset(npz)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(datasets))
    dataset = minari.load_dataset("lfbd/planning-multimodal/archive-v0")
    episodes = list(dataset.iterate_episodes())
    metadata = list(dataset.storage.get_episode_metadata(dataset.episode_indices))
    assert len(episodes) == len(metadata) == len(trajectories)
    for k in (0, len(episodes) - 1):
        episode = episodes[k]
        np.testing.assert_allclose(episode.observations, trajectories[k])
        # planning records steps: the displacements, and rewards per segment
        np.testing.assert_allclose(np.diff(trajectories[k], axis=0), episode.actions)
        assert episode.rewards.sum() == pytest.approx(fields["reward"][k])
        assert episode.terminations[-1] == fields["valid"][k]
        assert episode.truncations[-1] == (not fields["valid"][k])
        np.testing.assert_allclose(metadata[k]["code"], fields["code"][k])
        assert metadata[k]["archive_index"] == fields["cell"][k]
        assert metadata[k]["mode"] in ("above", "below")
    # A second export into the same folder is refused, not merged.
    assert main(argv) == 2


def test_an_environment_without_steps_exports_state_only(
    small_run, tmp_path, monkeypatch
):
    minari = pytest.importorskip("minari")
    from lfbd._run import load_run
    from lfbd.views._minari_export import write_minari

    run = load_run(small_run)
    run.environment.transitions = lambda params, seeds=None: None  # records none
    dataset_id = write_minari(run, tmp_path, valid_only=True)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dataset = minari.load_dataset(dataset_id)
    episode = next(dataset.iterate_episodes())
    assert episode.actions.shape == (len(episode.observations) - 1, 0)
    assert episode.rewards[:-1].sum() == 0 and episode.terminations[-1]


def test_plugins_check_prints_one_line_per_check(capsys):
    assert main(["plugins", "check", "gmm-topm"]) == 0
    out = capsys.readouterr().out
    assert "ok    encoder gmm-topm  fit_returns_self" in out
    assert "ok    encoder gmm-topm  save_load_round_trip" in out
    assert out.strip().endswith("All checks pass.")


def test_plugins_check_fails_on_a_broken_plugin(capsys):
    from lfbd.encoders import GMMTopMEncoder
    from lfbd.registry import _plugins as plugins

    class ReturnsNothing(GMMTopMEncoder):
        def fit(self, demos):
            super().fit(demos)

    plugins.register("encoders", "returns-nothing", ReturnsNothing)
    try:
        assert main(["plugins", "check", "returns-nothing"]) == 1
    finally:
        plugins.unregister("encoders", "returns-nothing")
    out = capsys.readouterr().out
    assert (
        "FAIL  encoder returns-nothing  fit_returns_self: fit must return self." in out
    )
    assert "of the checks failed (encoders)." in out


def test_plugins_check_takes_the_plugins_parameters(capsys):
    assert main(["plugins", "check", "gymnasium"]) == 1
    assert "cannot be built with no parameters" in capsys.readouterr().out
    args = ["plugins", "check", "gymnasium", "--set", "id=CartPole-v1"]
    assert main([*args, "--set", "policy={name: linear}"]) == 0
    assert "ok    environment gymnasium  rebuild_from_spec" in capsys.readouterr().out


def test_plugins_check_refuses_an_unknown_name(capsys):
    assert main(["plugins", "check", "no-such-plugin"]) == 2
    assert "no plugin named 'no-such-plugin'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:  # a name only after 'check'
        main(["plugins", "gmm-topm"])
    assert exit_.value.code == 2


def test_a_bare_ctrl_c_says_interrupted(monkeypatch, capsys):
    import lfbd.cli._commands

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setitem(lfbd.cli._commands.HANDLERS, "experiments", interrupted)
    assert main(["experiments"]) == 130
    assert capsys.readouterr().err == "lfbd: interrupted\n"
