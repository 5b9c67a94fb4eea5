"""Post-hoc search and analysis on a small planning run."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import lfbd
from lfbd.cli._main import main
from lfbd.envs import (
    EnvironmentSpec,
    PlanningEnvironment,
    SecondObstaclePlanningEnvironment,
)
from lfbd.evaluators import LocalEvaluator
from lfbd.store._trajectory_files import TrajectoryFileError, load_trajectory
from lfbd.views import search
from lfbd.views._analysis import analyse, resample

SMALL = ["evaluations=4000", "initial_samples=1000", "batch_size=500"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("search") / "run"
    lfbd.run("planning-multimodal", overrides=SMALL, out=out, progress=False)
    return lfbd.load_run(out)


def test_constraint_search_returns_only_elites_valid_there(run):
    found = search.by_constraint(run, "planning-second-obstacle")
    assert 0 < len(found) < len(run.archive)
    rollouts = SecondObstaclePlanningEnvironment().evaluate(search.solutions(found))
    assert rollouts.valid.all()
    np.testing.assert_allclose(found["constraint_reward"], rollouts.reward)
    assert found["constraint_reward"].is_monotonic_decreasing
    everything = search.by_constraint(run, {"name": "planning"})
    assert len(everything) == int(run.archive.data("valid").sum())


def test_a_recheck_draws_every_valid_elite_and_a_seeded_sample_of_the_others():
    valid = np.zeros(1000, dtype=bool)
    valid[::10] = True
    rows = search.recheck_rows(valid, 50, seed=3)
    assert rows[valid].all() and int(rows[~valid].sum()) == 50
    np.testing.assert_array_equal(rows, search.recheck_rows(valid, 50, seed=3))
    assert not np.array_equal(rows, search.recheck_rows(valid, 50, seed=4))
    assert search.recheck_rows(valid, 900, seed=3).all()  # fewer others than asked
    np.testing.assert_array_equal(search.recheck_rows(valid, 0, seed=3), valid)


def test_the_disagreement_bound_is_clopper_pearsons():
    # none of n found: the bound solves (1 - p)^n = 0.05
    assert search.disagreement_bound(0, 2000) == pytest.approx(1 - 0.05 ** (1 / 2000))
    assert search.disagreement_bound(0, 2000) < search.disagreement_bound(3, 2000)
    assert search.disagreement_bound(0, 200) > search.disagreement_bound(0, 2000)
    assert search.disagreement_bound(0, 0) == search.disagreement_bound(4, 4) == 1.0


def test_a_recheck_of_the_runs_own_environment_samples_the_not_valid(
    tmp_path, monkeypatch, capsys
):
    """A constraint naming the run's environment re-simulates the valid elites
    and ``recheck`` of the others; the summary says how many went unchecked, the
    disagreements and the bound; ``recheck: all`` re-simulates every elite. A run
    with a progress bar shows the re-check's too."""
    monkeypatch.setattr(search, "PROGRESS_BATCH", 16)
    figures = {}
    for recheck in (40, "all"):
        result = lfbd.run(
            "planning-multimodal",
            overrides=[*SMALL, "constraints=[planning]", f"recheck={recheck}"],
            out=tmp_path / str(recheck),
            progress=recheck == 40,
        )
        figures[recheck] = result.summary["constraints"]["planning"]
        shown = capsys.readouterr().err
        assert ("re-check: planning" in shown) is (recheck == 40)
    valid = int(result.archive.data("valid").sum())
    sampled, every = figures[40], figures["all"]
    assert every == {
        "elites": len(result.archive),
        "valid_solutions": valid,
        "valid_in_both": valid,
        "valid_only_there": 0,
        "valid_only_here": 0,
    }
    assert sampled["elites"] == valid + 40
    assert sampled["unchecked"] == len(result.archive) - valid - 40
    assert sampled["disagreements"] == 0 and sampled["valid_solutions"] == valid
    assert sampled["disagreement_bound_95"] == search.disagreement_bound(0, 40)
    found = pd.read_csv(tmp_path / "40" / "search" / "constraint-planning.csv")
    assert len(found) == valid


def test_resimulation_on_an_evaluator_equals_the_in_process_one(run, monkeypatch):
    spec = EnvironmentSpec("planning-second-obstacle", {})
    here, here_rollouts = search.resimulate_in(run, spec)
    with LocalEvaluator(spec) as evaluator:
        there, rollouts = search.resimulate_in(run, spec, evaluator=evaluator)
        # in batches under a bar: the same rollouts in the same order
        monkeypatch.setattr(search, "PROGRESS_BATCH", 7)
        _, batched = search.resimulate_in(
            run, spec, evaluator=evaluator, progress="test"
        )
    pd.testing.assert_frame_equal(here, there)
    np.testing.assert_array_equal(rollouts.states.states, here_rollouts.states.states)
    np.testing.assert_array_equal(batched.states.states, rollouts.states.states)
    np.testing.assert_array_equal(batched.states.offsets, rollouts.states.offsets)
    np.testing.assert_array_equal(batched.valid, rollouts.valid)
    assert len(there) == len(run.archive) and there["constraint_valid"].dtype == bool
    pd.testing.assert_frame_equal(
        search.valid_there(there), search.by_constraint(run, spec)
    )


def test_an_experiment_name_stands_for_its_environment(run):
    by_name = search.by_constraint(run, "planning-upper")  # the planning environment
    assert len(by_name) == int(run.archive.data("valid").sum())
    with pytest.raises(ValueError, match="'planing' is neither a registered"):
        search.as_environment("planing")


def test_parameters_with_other_bounds_are_flagged(run):
    with pytest.warns(UserWarning, match="parameter bounds .* differ from the run's"):
        search.by_constraint(run, {"name": "planning", "param_space": "unit"})


def test_closest_to_a_demo_taken_from_the_archive_returns_that_elite_first(run):
    data = run.archive.data()
    i = int(np.flatnonzero(data["valid"])[7])
    states = run.environment.evaluate(data["solution"][i : i + 1]).states[0]
    with pytest.raises(ValueError, match="codes of encoder 'gmm-topm' are discrete"):
        search.closest_to_demo(run, states, distance="euclidean")
    for distance in ("encoder", "hamming"):
        found = search.closest_to_demo(run, states, n=5, distance=distance)
        assert len(found) == 5
        assert found["distance"].iloc[0] == 0.0
        assert found["distance"].is_monotonic_increasing
        np.testing.assert_array_equal(search.measures(found)[0], data["measures"][i])
    assert found.attrs["query_code"] == list(data["measures"][i])


def test_closest_to_demo_reads_files(run, tmp_path):
    demo = PlanningEnvironment(demo_seed=99).demos()[3]
    np.save(tmp_path / "d.npy", demo)
    np.savez(tmp_path / "d.npz", states=demo)
    np.savetxt(tmp_path / "d.csv", demo, delimiter=",", header="x,y", comments="")
    results = [
        search.closest_to_demo(run, tmp_path / f"d.{ext}", n=3)
        for ext in ("npy", "npz", "csv")
    ]
    for other in results[1:]:
        np.testing.assert_array_equal(other["index"], results[0]["index"])


def test_by_likelihood_orders_and_filters(run):
    most = search.by_likelihood(run, n=10)
    least = search.by_likelihood(run, n=10, most=False, valid_only=False)
    assert most["valid"].all() and len(most) == 10
    assert most["log_likelihood"].is_monotonic_decreasing
    assert least["log_likelihood"].is_monotonic_increasing
    assert least["log_likelihood"].iloc[0] == run.archive.data("log_likelihood").min()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (
            np.zeros((10, 3)),
            "dimension 3, but the environment's states have dimension 2",
        ),
        (
            np.array([[0.0, 1.0], [np.nan, 2.0]]),
            r"state 1 \(counting from 0\), coordinate 0 is nan",
        ),
        (np.zeros((1, 2)), "at least 2 states, got 1"),
        (np.zeros(5), r"expected one state per row"),
    ],
)
def test_bad_query_arrays_and_files_fail_with_one_sentence(
    run, tmp_path, content, message
):
    with pytest.raises(TrajectoryFileError, match=message):
        search.closest_to_demo(run, content)
    path = tmp_path / "q.npy"
    np.save(path, content)
    with pytest.raises(TrajectoryFileError, match=message):
        load_trajectory(path, 2)


def test_bad_files(tmp_path, monkeypatch):
    empty = tmp_path / "e.csv"
    empty.write_text("")
    with pytest.raises(TrajectoryFileError, match="empty"):
        load_trajectory(empty)
    ragged = tmp_path / "r.csv"
    ragged.write_text("x,y\n1,2\n3\n")  # a header, then a short row on line 3
    with pytest.raises(TrajectoryFileError, match=r"r\.csv, line 3: 1 values, where"):
        load_trajectory(ragged)
    with pytest.raises(TrajectoryFileError, match="no such file"):
        load_trajectory(tmp_path / "missing.npy")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(TrajectoryFileError, match=f"looked for {tmp_path}/gone.csv"):
        load_trajectory("gone.csv")
    (tmp_path / "x.txt").write_text("1 2")
    with pytest.raises(TrajectoryFileError, match="unknown trajectory format"):
        load_trajectory(tmp_path / "x.txt")


def test_cli_search_writes_results_and_rejects_bad_queries(run, tmp_path, capsys):
    folder = str(run.path)
    assert (
        main(
            [
                "search",
                folder,
                "--likelihood",
                "most",
                "--n",
                "4",
                "--out",
                str(tmp_path / "s"),
            ]
        )
        == 0
    )
    rows = json.loads((tmp_path / "s" / "likelihood-most.json").read_text())
    assert len(rows) == 4 and (tmp_path / "s" / "likelihood-most.png").is_file()
    assert (
        main(
            [
                "search",
                folder,
                "--constraint",
                "planning-second-obstacle",
                "--out",
                str(tmp_path / "s"),
            ]
        )
        == 0
    )
    assert (tmp_path / "s" / "constraint-planning-second-obstacle.csv").is_file()
    # The same search again, and one with a name: nothing is overwritten.
    for extra in ([], ["--name", "second obstacle"]):
        args = ["search", folder, "--constraint", "planning-second-obstacle", *extra]
        assert main([*args, "--out", str(tmp_path / "s")]) == 0
    names = sorted(p.name for p in (tmp_path / "s").glob("*.csv"))
    assert names == [
        "constraint-planning-second-obstacle-2.csv",
        "constraint-planning-second-obstacle.csv",
        "likelihood-most.csv",
        "second_obstacle.csv",
    ]
    demo = tmp_path / "demo.csv"
    np.savetxt(demo, PlanningEnvironment(demo_seed=5).demos()[0], delimiter=",")
    assert (
        main(
            ["search", folder, "--match-demo", str(demo), "--out", str(tmp_path / "s")]
        )
        == 0
    )
    assert (tmp_path / "s" / "match-demo-demo.csv").is_file()
    capsys.readouterr()
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n4,5,6\n")
    assert main(["search", folder, "--match-demo", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.csv: states have dimension 3" in err and "Traceback" not in err


def test_resample_keeps_ends_and_interpolates():
    traj = np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 4.0]])
    out = resample([traj, traj[:2]], length=5)
    assert out.shape == (2, 5, 2)
    np.testing.assert_allclose(out[0, :, 0], [0, 0.5, 1, 1.5, 2])
    np.testing.assert_allclose(out[1, -1], [1.0, 2.0])


def test_analysis_in_the_summary(run):
    analysis = run.summary["analysis"]
    assert analysis == analyse(run)
    modes = analysis["modes"]
    assert modes["demonstrations"] == {"above": 14, "below": 14}
    assert set(modes["valid_elites"]) == {"above", "below"}
    assert sum(modes["valid_elites"].values()) == analysis["valid_elites"]
    coverage = analysis["coverage"]
    assert len(coverage["per_demo_nearest_valid"]) == 28
    assert coverage["nearest_valid_mean"] <= coverage["closest_code_mean"]
    assert 0 < analysis["beyond_demonstrations"] < analysis["valid_elites"]
    # planning's likeliest elites run nearer the demonstrations than the median one
    likeliest = coverage["likeliest_nearest_demo_mean"]
    assert 0 < likeliest < coverage["valid_nearest_demo_median"]


@pytest.mark.slow
@pytest.mark.xdist_group("ray")
def test_cli_constraint_search_on_ray_workers_matches_in_process(run, tmp_path):
    import ray

    connected = ray.is_initialized()  # a test session's Ray is used, and left
    out = str(tmp_path / "s")
    for extra in ([], ["--workers", "2"]):
        args = ["search", str(run.path), "--constraint", "planning-second-obstacle"]
        assert main([*args, *extra, "--out", out]) == 0
    local = pd.read_csv(tmp_path / "s" / "constraint-planning-second-obstacle.csv")
    on_ray = pd.read_csv(tmp_path / "s" / "constraint-planning-second-obstacle-2.csv")
    pd.testing.assert_frame_equal(local, on_ray)
    assert ray.is_initialized() == connected
