"""The batch twin against highway-env: same trajectories, lengths, validity, rewards."""

from __future__ import annotations

import numpy as np
import pytest

from lfbd.config._loading import load_config
from lfbd_highway import PARAM_DIM, HighwayOvertakingEnvironment, TwinScene

pytestmark = pytest.mark.slow  # highway-env episodes

#: The largest position difference accepted: the same arithmetic, rounded
#: differently in places (libm against numpy's own transcendental functions).
POSITION_TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def highway_env():
    return HighwayOvertakingEnvironment(simulator="highway-env")


@pytest.fixture(scope="module")
def twin():
    return HighwayOvertakingEnvironment(simulator="twin")


def assert_same_rollouts(expected, actual):
    np.testing.assert_array_equal(expected.states.lengths, actual.states.lengths)
    np.testing.assert_array_equal(expected.valid, actual.valid)
    for key in ("crashed", "passed"):
        np.testing.assert_array_equal(expected.info[key], actual.info[key])
    np.testing.assert_allclose(expected.reward, actual.reward, rtol=0, atol=1e-12)
    a, b = expected.states.states, actual.states.states
    assert np.abs(a[:, :2] - b[:, :2]).max() <= POSITION_TOLERANCE
    heading_a = np.arctan2(a[:, 3], a[:, 2])
    heading_b = np.arctan2(b[:, 3], b[:, 2])
    gap = np.abs(np.angle(np.exp(1j * (heading_a - heading_b))))
    assert gap.max() <= 1e-12


def test_random_policies_drive_the_same_episodes(highway_env, twin):
    rng = np.random.default_rng(7)
    # Wide parameters leave the road within a few steps; narrow ones drive on and
    # often crash into the obstacle (through highway-env's "will intersect" push).
    params = np.concatenate(
        [
            rng.uniform(-1, 1, (150, PARAM_DIM)),
            rng.uniform(-0.2, 0.2, (150, PARAM_DIM)),
        ]
    )
    expected, actual = highway_env.evaluate(params), twin.evaluate(params)
    assert expected.info["crashed"].sum() >= 10
    assert (~expected.info["crashed"] & (expected.states.lengths < 151)).sum() >= 10
    assert_same_rollouts(expected, actual)


def test_the_demonstration_drivers_drive_the_same_episodes(highway_env, twin):
    np.testing.assert_array_equal(highway_env.demos().offsets, twin.demos().offsets)
    difference = np.abs(highway_env.demos().states - twin.demos().states)
    assert difference[:, :2].max() <= POSITION_TOLERANCE
    assert difference[:, 2:].max() <= 1e-12


def test_the_scripted_drivers_match_including_failing_ones(highway_env, twin):
    rng = np.random.default_rng(3)
    rows, noise = zip(
        *(highway_env._driver(rng, side) for side in [1, -1] * 40), strict=True
    )
    drivers, noise = np.array(rows), np.array(noise)
    drivers[::4, 1] *= 5.0  # sharp: some overshoot the outer lane and leave the road
    drivers[1::4, 0] = 60  # late: some hit the obstacle
    drivers[2::8, 5] = 3  # slow to react: some weave off the road
    noise[3::8] *= 10  # shaky: some steer off the road
    a_states, a_crashed, a_off = highway_env.drive_drivers(drivers, noise)
    b_states, b_crashed, b_off = twin.drive_drivers(drivers, noise)
    assert a_crashed.any() and a_off.any() and not (a_crashed | a_off).all()
    np.testing.assert_array_equal(a_states.offsets, b_states.offsets)
    np.testing.assert_array_equal(a_crashed, b_crashed)
    np.testing.assert_array_equal(a_off, b_off)
    assert np.abs(a_states.states - b_states.states).max() <= POSITION_TOLERANCE


def test_the_constraint_is_the_runs_scene_on_highway_env():
    config = load_config(
        "highway-upper", ["environment.obstacle_x=60", "environment.duration=10"]
    )
    (constraint,) = config.constraints
    assert constraint.name == "highway"
    assert constraint.kwargs == {
        **config.environment.kwargs,
        "simulator": "highway-env",
    }
    assert constraint.kwargs["obstacle_x"] == 60
    assert constraint.kwargs["demos"] == "upper"


def test_a_changed_scene_is_simulated_alike():
    scene = {"obstacle_x": 50.0, "duration": 6.0, "ego_speed": 15.0}
    params = np.random.default_rng(1).uniform(-0.3, 0.3, (60, PARAM_DIM))
    expected = HighwayOvertakingEnvironment(**scene).evaluate(params)
    actual = HighwayOvertakingEnvironment(**scene, simulator="twin").evaluate(params)
    assert expected.states.lengths.max() == 61
    assert_same_rollouts(expected, actual)


def test_bad_simulator_and_shapes_are_named():
    with pytest.raises(ValueError, match="simulator must be 'highway-env' or 'twin'"):
        HighwayOvertakingEnvironment(simulator="numba")
    scene = HighwayOvertakingEnvironment(simulator="twin").twin()
    assert isinstance(scene, TwinScene) and scene.n_steps == 150
    with pytest.raises(ValueError, match=r"expected \(n, 201\)"):
        scene.drive_policies(np.zeros((3, 200)))
    with pytest.raises(ValueError, match=r"expected \(n, 7\)"):
        scene.drive_drivers(np.zeros(5))
    with pytest.raises(
        ValueError, match=r"noise has shape \(2, 10\); expected \(2, 150\)"
    ):
        scene.drive_drivers(np.zeros((2, 7)), np.zeros((2, 10)))


def test_the_twin_passes_the_conformance_checks():
    from lfbd.envs import EnvironmentSpec
    from lfbd.testing import check_environment

    check_environment(EnvironmentSpec("highway", {"simulator": "twin"}), n=64)
