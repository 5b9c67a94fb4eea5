"""End-to-end runs of the planning experiment."""

import json
import pickle

import numpy as np
import pandas as pd
import pytest
from ribs.archives import ArchiveBase

import lfbd
from lfbd.store._archive_file import read_header

SMALL = ["evaluations=4000", "initial_samples=1000", "batch_size=500"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    return lfbd.run("planning-multimodal", overrides=SMALL, out=out, progress=False)


def test_valid_elites_pass_on_both_sides_of_the_obstacle(finished):
    data = finished.archive.data()
    valid = data["valid"]
    assert valid.sum() > 50
    paths = finished.environment.paths(data["solution"][valid])
    sides = finished.environment.passing_side(paths)
    assert (sides > 0).sum() > 10 and (sides < 0).sum() > 10


def test_stored_fields_agree_with_a_fresh_rollout(finished):
    data = finished.archive.data()
    rollouts = finished.environment.evaluate(data["solution"])
    codes, log_likelihood = finished.encoder.encode_and_score(rollouts.states)
    np.testing.assert_array_equal(data["valid"], rollouts.valid)
    np.testing.assert_allclose(data["objective"], rollouts.reward)
    np.testing.assert_array_equal(data["measures"], codes)
    np.testing.assert_allclose(data["log_likelihood"], log_likelihood)


def test_valid_trajectories_are_simulated_once(finished):
    data = finished.archive.data()
    states = finished.valid_trajectories()
    assert states is finished.valid_trajectories()
    expected = finished.environment.evaluate(data["solution"][data["valid"]]).states
    np.testing.assert_array_equal(states.states, expected.states)


def test_run_folder_contents(finished):
    path = finished.path
    for name in (
        "config.yaml",
        "archive.npz",
        "encoder.json",
        "encoder.npz",
        "demos.npz",
        "metrics.csv",
        "summary.json",
        "trajectories.png",
        "archive_growth.png",
    ):
        assert (path / name).is_file(), name
    assert not list(path.glob("*.pkl"))  # no pickle in a run folder
    summary = json.loads((path / "summary.json").read_text())
    assert summary["evaluations"] == 4000
    assert summary["total_solutions"] == len(finished.archive)
    assert summary["valid_solutions"] == int(finished.archive.data("valid").sum())
    for key in ("qd_score", "wall_time_s", "cpu_time_s"):
        assert summary[key] > 0
    metrics = pd.read_csv(path / "metrics.csv")
    assert list(metrics["evaluations"]) == list(range(500, 4001, 500))
    assert (metrics["phase"] == "initial").sum() == 2
    assert metrics["archive_size"].iloc[-1] == len(finished.archive)
    assert metrics["archive_size"].is_monotonic_increasing


def test_archive_file_is_plain_numpy(finished):
    with np.load(finished.path / "archive.npz", allow_pickle=False) as npz:
        objective = npz["field/objective"]
    assert len(objective) == len(finished.archive)
    header = read_header(finished.path / "archive.npz")
    assert header["archive_type"] == "hashed" and header["encoder"] == "gmm-topm"


def test_load_run_gives_back_the_same_archive(finished):
    loaded = lfbd.load_run(finished.path)
    assert isinstance(loaded.archive, ArchiveBase)
    assert loaded.config == finished.config
    a, b = finished.archive.data(), loaded.archive.data()
    order_a, order_b = np.argsort(a["index"]), np.argsort(b["index"])
    for field in (
        "solution",
        "objective",
        "measures",
        "valid",
        "log_likelihood",
        "index",
    ):
        np.testing.assert_array_equal(a[field][order_a], b[field][order_b])
    assert loaded.archive.stats.qd_score == pytest.approx(
        finished.archive.stats.qd_score
    )
    demo_codes = loaded.encoder.encode(loaded.environment.demos())
    np.testing.assert_array_equal(demo_codes, finished.encoder.encode(finished.demos))


def test_same_config_and_seed_give_the_same_archive(finished):
    again = lfbd.run("planning-multimodal", overrides=SMALL, progress=False, save=False)
    a, b = finished.archive.data(), again.archive.data()
    for field in a:
        np.testing.assert_array_equal(a[field], b[field])
    other = lfbd.run(
        "planning-multimodal", overrides=SMALL, seed=1, progress=False, save=False
    )
    assert not np.array_equal(other.archive.data("objective"), a["objective"])


@pytest.mark.parametrize(
    "overrides",
    [
        ["encoder.name=gmm-topm-likelihood", "archive.name=hashed"],
        ["encoder.n_components=5", "encoder.m=2", "archive.name=grid"],
        ["archive.name=cvt", "archive.centroids=200", "archive.samples=5000"],
        [
            "encoder.name=gmm-frequency",
            "~encoder.m",
            "encoder.n_components=4",
            "archive.name=grid",
            "archive.resolution=3",
        ],
        ["emitters=[{name: gaussian, sigma: 0.3}, {name: iso-line}, {name: cma-me}]"],
    ],
)
def test_other_encoders_archives_and_emitters(overrides):
    overrides = [o for o in overrides if not o.startswith("~")]
    if "encoder.name=gmm-frequency" in overrides:
        config = lfbd.load_config("planning-multimodal", SMALL)
        raw = config.to_dict()
        raw["encoder"] = {"name": "gmm-frequency", "n_components": 4}
        raw["archive"] = {"name": "grid", "resolution": 3}
        result = lfbd.run(raw, progress=False, save=False)
    else:
        result = lfbd.run(
            "planning-multimodal",
            overrides=SMALL + overrides,
            progress=False,
            save=False,
        )
    assert result.summary["evaluations"] == 4000
    assert len(result.archive) > 10
    assert set(result.archive.field_list) >= {"valid", "log_likelihood"}


def test_constraints_are_checked_at_the_end_of_a_run(tmp_path):
    out = tmp_path / "run"
    run = lfbd.run(
        "planning-multimodal",
        overrides=[*SMALL, "constraints=[planning-second-obstacle]"],
        out=out,
        progress=False,
    )
    figures = run.summary["constraints"]["planning-second-obstacle"]
    data = run.archive.data()
    there = lfbd.envs.make("planning-second-obstacle").evaluate(data["solution"]).valid
    assert figures == {
        "elites": len(data["solution"]),
        "valid_solutions": int(there.sum()),
        "valid_in_both": int((there & data["valid"]).sum()),
        "valid_only_there": int((there & ~data["valid"]).sum()),
        "valid_only_here": int((~there & data["valid"]).sum()),
    }
    assert 0 < figures["valid_solutions"] < figures["elites"]
    saved = json.loads((out / "summary.json").read_text())["constraints"]
    assert saved == run.summary["constraints"]
    found = pd.read_csv(out / "search" / "constraint-planning-second-obstacle.csv")
    assert len(found) == figures["valid_solutions"]
    for png in ("constraint-planning-second-obstacle", "-side-by-side"):
        name = (
            png if png.startswith("c") else f"constraint-planning-second-obstacle{png}"
        )
        assert (out / "search" / f"{name}.png").stat().st_size > 1000


def test_demonstrations_from_another_environment(tmp_path):
    second = lfbd.run(
        "planning-multimodal",
        overrides=[*SMALL, "demos={environment: planning-lower}", "plots=false"],
        save=False,
        progress=False,
    )
    lower = lfbd.envs.make("planning", demos="lower").demos()
    np.testing.assert_array_equal(second.demos.states, lower.states)
    with pytest.raises(lfbd.ConfigError, match="has 4-D states; environment"):
        lfbd.run(
            "planning-multimodal",
            overrides=[
                *SMALL,
                "demos={environment: {name: gymnasium, id: CartPole-v1}}",
            ],
            out=tmp_path / "never",
            progress=False,
        )
    assert not (tmp_path / "never").exists()


def test_the_commands_have_top_level_python_counterparts(tmp_path):
    import lfbd

    assert {"run", "resume", "analyse", "plot", "ablate", "load_run"} <= set(
        lfbd.__all__
    )
    assert "Any" not in dir(lfbd) and "importlib" not in dir(lfbd)
    assert "views" in dir(lfbd)  # the public subpackages are listed
    result = lfbd.run(
        "planning-lower",
        overrides=["evaluations=1000", "initial_samples=500", "batch_size=500"],
        out=tmp_path / "run",
        progress=False,
    )
    (tmp_path / "run" / "trajectories.png").unlink()
    analysis = lfbd.analyse(result.path)
    assert (tmp_path / "run" / "analysis.json").is_file()
    assert analysis["valid_elites"] == result.summary["valid_solutions"]
    assert lfbd.plot(result)[0] == tmp_path / "run" / "trajectories.png"
    assert (tmp_path / "run" / "trajectories.png").is_file()


def test_the_post_run_steps_read_the_searchs_own_rollouts(tmp_path, monkeypatch):
    """The analysis reads the valid elites' states the search's rollouts gave: no
    rollout beyond the search's batches, none in the driver; its figures are those
    of a re-simulation in this process."""
    import lfbd._run
    from lfbd.evaluators import LocalEvaluator
    from lfbd.views._analysis import analyse

    batches: list[int] = []
    evaluate = LocalEvaluator.evaluate

    def counted(self, params, seeds):
        batches.append(len(params))
        return evaluate(self, params, seeds)

    def in_the_driver(*args, **kwargs):
        raise AssertionError("re-simulated in the driver")

    monkeypatch.setattr(LocalEvaluator, "evaluate", counted)
    monkeypatch.setattr(lfbd._run, "resimulate", in_the_driver)
    run = lfbd.run(
        "planning-multimodal",
        overrides=["evaluations=2000", "initial_samples=1000", "plots=false"],
        out=tmp_path / "run",
        progress=False,
    )
    assert int(run.archive.data()["valid"].sum()) > 0
    assert batches == [1000, 1000]  # the search's two batches only
    assert run.evaluator is None  # closed with the search's evaluator
    monkeypatch.undo()
    loaded = lfbd.load_run(tmp_path / "run")
    here = json.loads(json.dumps(analyse(loaded)))
    assert here == loaded.summary["analysis"]


def test_without_the_searchs_states_the_elites_re_simulate_on_its_evaluator(
    finished, monkeypatch
):
    """A resumed run holds no states from before its checkpoint: its post-run
    steps re-simulate, on the evaluator its search ran on, not in the driver."""
    import dataclasses

    import lfbd._run
    from lfbd.archives._elite_states import EliteStates
    from lfbd.envs import EnvironmentSpec
    from lfbd.evaluators import LocalEvaluator

    def in_the_driver(*args, **kwargs):
        raise AssertionError("re-simulated in the driver")

    monkeypatch.setattr(lfbd._run, "resimulate", in_the_driver)
    resumed = pickle.loads(pickle.dumps(EliteStates()))  # what a checkpoint restores
    spec = EnvironmentSpec("planning", finished.config.environment.kwargs)
    with LocalEvaluator(spec) as evaluator:
        run = dataclasses.replace(
            finished, elite_states=resumed, evaluator=evaluator, _valid_states=None
        )
        states = run.valid_trajectories()
    np.testing.assert_array_equal(states.states, finished.valid_trajectories().states)


def test_the_budget_is_never_exceeded(tmp_path):
    """``evaluations=2000`` with 500 initial samples and batches of 1000 ran 2500."""
    result = lfbd.run(
        "planning-lower",
        overrides=["evaluations=2000", "initial_samples=500", "batch_size=1000"],
        save=False,
        progress=False,
    )
    assert result.summary["evaluations"] == 2000
    assert list(result.metrics["evaluations"]) == [500, 1500, 2000]
    assert len(result.archive) <= 2000
