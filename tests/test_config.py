"""Config loading, overrides and validation."""

import pytest
import yaml

from lfbd.config._loading import load_config
from lfbd.config._schema import experiment_names
from lfbd.config._tree import ConfigError

BASE = {
    "name": "t",
    "evaluations": 2000,
    "initial_samples": 500,
    "batch_size": 100,
    "environment": {"name": "planning"},
    "encoder": {"name": "gmm-topm", "n_components": 10, "m": 4},
    "emitters": [{"name": "gaussian", "sigma": 0.3}],
}


def test_shipped_experiments_load_with_paper_settings():
    names = experiment_names()
    for variant in ("multimodal", "upper", "lower"):
        for suffix in ("", "-likelihood"):
            assert f"planning-{variant}{suffix}" in names
    multimodal = load_config("planning-multimodal")
    assert (multimodal.evaluations, multimodal.initial_samples) == (100_000, 10_000)
    assert multimodal.encoder.kwargs == {"n_components": 20, "m": 6}
    upper = load_config("planning-upper-likelihood")
    assert upper.encoder.name == "gmm-topm-likelihood"
    assert upper.encoder.kwargs["n_components"] == 10
    assert upper.environment.kwargs == {"demos": "upper"}
    assert upper.name == "planning-upper-likelihood"


def test_overrides_and_seed():
    config = load_config(
        BASE, ["evaluations=3000", "encoder.m=3", "emitters.0.sigma=0.1"], seed=7
    )
    assert config.evaluations == 3000
    assert config.encoder.kwargs["m"] == 3
    assert config.emitters[0].kwargs["sigma"] == 0.1
    assert config.seed == 7
    assert load_config(BASE, {"encoder.m": 2}).encoder.kwargs["m"] == 2


def test_resolved_config_round_trips():
    config = load_config(BASE)
    assert load_config(config.to_dict()) == config


def test_a_key_added_later_leaves_older_configs_and_their_checkpoints_alone():
    # BASE's identity as lfbd computed it before ``constraint_evaluator`` existed:
    # its checkpoints must still resume.
    config = load_config(BASE)
    assert "constraint_evaluator" not in config.to_dict()
    assert config.identity == (
        "f4d69fe61e328cc2590d6f4b249b0b596bb4f12ccb7954e13c1d233901e0875a"
    )
    on_actors = load_config(BASE, ["constraint_evaluator={name: ray, workers: 2}"])
    assert on_actors.to_dict()["constraint_evaluator"] == {"name": "ray", "workers": 2}
    assert load_config(on_actors.to_dict()) == on_actors
    assert on_actors.identity != config.identity


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["evaluatons=5"],
            r"unknown config key 'evaluatons'. Did you mean 'evaluations'\?",
        ),
        (["evaluations=-1"], r"'evaluations' = -1: Input should be greater than 0"),
        (["evaluations=abc"], r"'evaluations' = 'abc'"),
        (
            ["initial_samples=5000"],
            r"exceeds evaluations \(\d+\); set initial_samples too, at most",
        ),
        (
            ["encoder.mm=2"],
            r"encoder.mm is not a parameter of encoder 'gmm-topm'. Did you mean 'm'\?",
        ),
        (["encoder.name=nope"], r"encoder.name: Unknown encoder 'nope'"),
        (["archive.name=hashd"], r"Did you mean 'hashed'"),
        (["emitters.0.name=gauss"], r"emitters.0.name"),
        (["emitters.0.seed=3"], r"emitters.0.seed is set by lfbd itself"),
        (["evaluator.name=rya"], r"Unknown evaluator 'rya'. Did you mean 'ray'\?"),
        (["evaluator.name=ray", "evaluator.workrs=2"], r"Did you mean .workers.\?"),
        (["oops"], r"not of the form key=value"),
        (["encoder.m=abc"], r"encoder.m = 'abc': Input should be a valid integer"),
        (
            ["environment.demos=middle"],
            r"environment.demos = 'middle': Input should be",
        ),
        (["emitters.0.sigma=[a]"], r"emitters.0.sigma"),
        (["recheck=some"], r"'recheck=some': give 'all' or how many of the elites"),
        (["recheck=-5"], r"'recheck=-5': give 'all'"),
    ],
)
def test_bad_configs_get_one_sentence_naming_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config(BASE, overrides)


def test_missing_key_and_bad_files(tmp_path):
    incomplete = {k: v for k, v in BASE.items() if k != "encoder"}
    with pytest.raises(ConfigError, match=r"required config key 'encoder' is missing"):
        load_config(incomplete)
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.*not valid YAML"):
        load_config(bad)
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(ConfigError, match=r"empty.yaml.*is empty"):
        load_config(empty)
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="neither a YAML file nor a known experiment"):
        load_config("planning-multimodel")


def test_base_files_merge(tmp_path):
    (tmp_path / "a.yaml").write_text(
        "name: a\nevaluations: 10\ninitial_samples: 5\nbatch_size: 5\n"
        "environment: {name: planning}\nencoder: {name: gmm-topm, m: 2}\n"
        "emitters: [{name: gaussian}]\n"
    )
    (tmp_path / "b.yaml").write_text("base: a.yaml\nname: b\nencoder: {m: 3}\n")
    config = load_config(tmp_path / "b.yaml")
    assert config.name == "b" and config.evaluations == 10
    assert config.encoder.name == "gmm-topm" and config.encoder.kwargs == {"m": 3}


def test_demos_from_another_environment_and_constraints_by_any_name():
    config = load_config(
        BASE,
        [
            "demos={environment: planning-second-obstacle}",
            "constraints=[planning-second-obstacle, planning-upper, "
            "{name: planning, n_states: 20}]",
        ],
    )
    assert config.demos.environment.name == "planning-second-obstacle"
    # An experiment's name stands for its environment section.
    assert [(c.name, c.kwargs) for c in config.constraints] == [
        ("planning-second-obstacle", {}),
        ("planning", {"demos": "upper"}),
        ("planning", {"n_states": 20}),
    ]
    assert load_config(config.to_dict()) == config  # round trip


def test_a_constraint_on_the_runs_environment_starts_from_its_section():
    config = load_config(
        BASE,
        [
            "environment.param_space=unit",
            "environment.n_states=30",
            "constraints=[{name: planning, n_states: 20}, planning-second-obstacle]",
        ],
    )
    own, other = config.constraints
    # The run's keys, then the constraint's own: the same scene, changed as asked.
    assert own.kwargs == {"param_space": "unit", "n_states": 20}
    assert other.name == "planning-second-obstacle" and other.kwargs == {}
    assert load_config(config.to_dict()) == config  # resolved once, kept as written


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["demos={}"], r"demos takes exactly one of 'path' .* and 'environment'"),
        (["demos={path: a.npz, environment: planning}"], r"exactly one"),
        (["demos={environment: nope}"], r"demos.environment: 'nope' is neither"),
        (
            ["demos={environment: {name: nope}}"],
            r"demos.environment.name: Unknown environment 'nope'",
        ),
        (
            ["constraints=[planing]"],
            r"constraints.0: 'planing' is neither a registered environment .* nor a "
            r"known experiment \(did you mean 'planning'\?\)",
        ),
        (["constraints=[{n_states: 3}]"], r"constraints.0: .* names no environment"),
        (["constraints=[{name: planning, n_stats: 3}]"], r"constraints.0.n_stats"),
    ],
)
def test_bad_demos_and_constraints_are_named(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config(BASE, overrides)


def test_relative_paths_in_a_config_file_resolve_from_its_folder(tmp_path, monkeypatch):
    folder = tmp_path / "project"
    folder.mkdir()
    (folder / "base.yaml").write_text(
        "base: planning-lower\nname: base\ndemos: {path: demos.npz}\n"
    )
    (folder / "sub").mkdir()
    (folder / "sub" / "run.yaml").write_text(
        "base: ../base.yaml\nname: run\ncallbacks: [{name: tensorboard, log_dir: tb}]\n"
    )
    monkeypatch.chdir(tmp_path)  # not the config's folder
    config = load_config(folder / "sub" / "run.yaml")
    # Each file's paths from that file's folder, as its base: is.
    assert config.demos.path == str(folder / "demos.npz")
    assert config.callbacks[0].kwargs["log_dir"] == "tb"  # inside the run folder
    # What the command line sets resolves from the working directory.
    again = load_config(folder / "sub" / "run.yaml", ["demos.path=mine.npz"])
    assert again.demos.path == str(tmp_path / "mine.npz")
    # The resolved config names the files themselves: read again, it means the same.
    copy = tmp_path / "elsewhere" / "config.yaml"
    copy.parent.mkdir()
    copy.write_text(yaml.safe_dump(again.to_dict()))
    assert load_config(copy).identity == again.identity
    absolute = load_config(
        folder / "sub" / "run.yaml", [f"demos.path={tmp_path}/x.npz"]
    )
    assert absolute.demos.path == f"{tmp_path}/x.npz"


def test_missing_plugins_of_a_config_tree_name_the_package(monkeypatch):
    from lfbd.config._tree import missing_plugins, named_plugins
    from lfbd.registry import _plugins as plugins

    tree = {
        "environment": {"name": "planning"},
        "encoder": {"name": "vae"},
        "emitters": [{"name": "gaussian"}, {"name": "no-such-emitter"}],
        "demos": {"environment": "franka-multimodal"},  # an experiment's name
    }
    assert named_plugins(tree) == [
        ("environments", "planning"),
        ("encoders", "vae"),
        ("emitters", "gaussian"),
        ("emitters", "no-such-emitter"),
        ("environments", "franka"),
    ]
    real = plugins.available
    monkeypatch.setattr(
        plugins,
        "available",
        lambda kind: {
            k: v for k, v in real(kind).items() if k not in ("vae", "franka")
        },
    )
    assert missing_plugins(tree) == [
        "encoder 'vae'",
        "emitter 'no-such-emitter'",
        "environment 'franka'",
    ]
