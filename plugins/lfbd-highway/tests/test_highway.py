"""The highway plugin: discovery, demonstrations, validity, a small run."""

from __future__ import annotations

import numpy as np
import pytest

import lfbd
from lfbd.envs import EnvironmentSpec, make
from lfbd.registry import _plugins as plugins
from lfbd_highway import PARAM_DIM, HighwayOvertakingEnvironment, TanhPolicy

pytestmark = pytest.mark.slow  # Ray / highway-env / subprocesses


@pytest.fixture(scope="module")
def env():
    return make("highway")


def test_found_through_its_entry_point():
    assert plugins.available("environments")["highway"].startswith("lfbd-highway ")
    assert plugins.load("environments", "highway") is HighwayOvertakingEnvironment


def test_policy_has_201_parameters_and_bounded_output():
    assert PARAM_DIM == 201
    policy = TanhPolicy(np.random.default_rng(0).uniform(-1, 1, PARAM_DIM))
    assert -1 <= policy(np.array([0.5, -1.0, 1.0, 0.0])) <= 1
    with pytest.raises(ValueError, match=r"expected \(201,\)"):
        TanhPolicy(np.zeros(200))


def test_demonstrations_are_valid_full_length_and_on_both_sides(env):
    demos = env.demos()
    assert len(demos) == 40
    np.testing.assert_array_equal(demos.lengths, 151)
    assert demos.state_dim == 4
    sides = env.passing_side(demos)
    assert (sides == 1).sum() == 20 and (sides == -1).sum() == 20
    for states in demos:
        _, valid, _ = env._score(states, crashed=False, off_road=False)
        assert valid


def test_demonstrations_drive_as_people_do(env):
    """Not lane-centred spikes: each driver keeps its own place in the lane and
    steers with a tremor, so the mixture's likelihood carries information."""
    demos = env.demos()
    settled = np.concatenate([d[60:90] for d in demos])  # in the target lane
    lane_offsets = settled[:, 1] - np.round(settled[:, 1] / 4.0) * 4.0
    assert 0.1 < lane_offsets.std() < 0.6  # metres off the lane centre
    assert np.abs(settled[:, 3]).max() > 1e-3  # the heading is never exactly 0
    rows, tremor = env._driver(np.random.default_rng(0), side=1)
    assert rows.shape == (7,) and tremor.shape == (150,)
    assert 0.005 < tremor.std() < 0.1
    assert np.corrcoef(tremor[:-1], tremor[1:])[0, 1] > 0.7  # smooth, not white


def test_the_likelihood_dimension_spreads_over_its_bins():
    """The shipped likelihood config fills more than half of the likelihood bins
    with valid elites even in a small run (bin 0 alone before the drivers were
    human-like)."""
    result = lfbd.run(
        "highway-multimodal-likelihood",
        overrides=["evaluations=30000", "initial_samples=10000", "constraints=[]"],
        save=False,
        progress=False,
    )
    data = result.archive.data()
    bins = data["measures"][data["valid"].astype(bool), -1]
    assert len(np.unique(bins)) >= 6
    demo_ll = result.encoder.log_likelihood(result.demos)
    likely = data["log_likelihood"][data["valid"].astype(bool)] >= demo_ll.min()
    assert likely.any()  # not every valid elite is beyond the demonstrations


def test_single_mode_demo_sets():
    upper = HighwayOvertakingEnvironment(demos="upper", n_demos_per_side=3).demos()
    lower = HighwayOvertakingEnvironment(demos="lower", n_demos_per_side=3).demos()
    env = HighwayOvertakingEnvironment()
    assert set(env.passing_side(upper)) == {1}
    assert set(env.passing_side(lower)) == {-1}


def test_driving_straight_crashes_and_is_invalid(env):
    rollouts = env.evaluate(np.zeros((1, PARAM_DIM)))
    assert rollouts.info["crashed"][0]
    assert not rollouts.valid[0]
    assert rollouts.states.lengths[0] < 151  # the episode ends at the crash
    assert rollouts.reward[0] < 0


def test_batch_rollouts_are_deterministic(env):
    params = np.random.default_rng(1).uniform(-1, 1, size=(5, PARAM_DIM))
    a, b = env.evaluate(params), env.evaluate(params[::-1])
    np.testing.assert_array_equal(a.reward, b.reward[::-1])
    np.testing.assert_array_equal(a.states[0], b.states[4])


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="demos must be"):
        HighwayOvertakingEnvironment(demos="left")


def test_small_run_finds_valid_elites_on_both_sides(tmp_path):
    """A small run of the shipped config: on the twin, its valid elites and a sample
    of 100 others re-checked in highway-env at the end."""
    result = lfbd.run(
        "highway-multimodal",
        overrides=[
            "evaluations=6000",
            "initial_samples=2000",
            "batch_size=500",
            "recheck=100",
        ],
        out=tmp_path / "run",
        progress=False,
    )
    assert result.config.environment.kwargs["simulator"] == "twin"
    check = result.summary["constraints"]["highway"]
    elites, valid = len(result.archive), result.summary["valid_solutions"]
    assert check["elites"] == valid + 100 and check["unchecked"] == elites - valid - 100
    assert check["valid_solutions"] == valid > 10
    assert check["valid_only_here"] == check["valid_only_there"] == 0
    assert check["disagreements"] == 0 and 0 < check["disagreement_bound_95"] < 0.05
    assert (tmp_path / "run" / "search" / "constraint-highway.csv").exists()
    data = result.archive.data()
    valid = data["valid"]
    assert valid.sum() >= 10
    rollouts = result.environment.evaluate(data["solution"][valid])
    sides = result.environment.passing_side(rollouts.states)
    assert (sides == 1).sum() >= 3 and (sides == -1).sum() >= 3
    assert (tmp_path / "run" / "trajectories.png").is_file()


def test_render_frames(env):
    frames = env.render_frames(np.zeros(PARAM_DIM))
    assert len(frames) > 10
    assert frames[0].ndim == 3 and frames[0].shape[2] == 3
    assert frames[0].dtype == np.uint8
    assert frames[0].std() > 0  # a drawn road, not a blank surface
    # The ego car in highway-env's ego green, the obstacle in its yellow.
    pixels = frames[0].reshape(-1, 3)
    for colour in ((50, 200, 0), (200, 200, 0)):
        assert (np.abs(pixels.astype(int) - colour).sum(axis=1) < 10).any(), colour


def test_cli_render_writes_a_gif(tmp_path):
    from PIL import Image

    from lfbd.cli._main import main

    lfbd.run(
        "highway-upper",
        overrides=["evaluations=1000", "initial_samples=1000"],
        out=tmp_path / "run",
        progress=False,
    )
    assert main(["render", str(tmp_path / "run"), "--elite", "0"]) == 0
    with Image.open(tmp_path / "run" / "elite-0.gif") as gif:
        assert gif.n_frames > 1


def test_the_highway_environment_passes_the_conformance_checks():
    from lfbd.testing import check_environment

    check_environment("highway", n=12)
    check_environment(EnvironmentSpec("highway", {"demos": "upper"}), n=8)


@pytest.mark.parametrize("simulator", ["twin", "highway-env"])
def test_transitions_replay_the_episodes_step_by_step(simulator):
    env = make("highway", simulator=simulator)
    params = np.random.default_rng(2).uniform(-1, 1, size=(4, PARAM_DIM))
    params[0] = 0.0  # drives straight into the obstacle: terminated
    rollouts = env.evaluate(params)
    steps = env.transitions(params)
    np.testing.assert_array_equal(steps.observations.states, rollouts.states.states)
    np.testing.assert_allclose([r.sum() for r in steps.rewards], rollouts.reward)
    assert steps.terminated[0] and rollouts.info["crashed"][0]
    # The recorded steering, replayed in highway-env, drives the same episode.
    scene = env.scene()
    state, _ = scene.reset(seed=0)
    for t, action in enumerate(steps.actions[1][:20]):
        state, *_ = scene.step(action)
        np.testing.assert_allclose(state, steps.observations[1][t + 1], atol=1e-6)
