"""The 2-D planning environment on hand-made paths."""

import itertools

import numpy as np
import pytest

from lfbd.envs import PlanningEnvironment, SecondObstaclePlanningEnvironment, make


@pytest.fixture
def env():
    return PlanningEnvironment()


def straight(y, n=50):
    x = np.linspace(-4, 4, n)
    return np.stack([x, np.full(n, float(y))], axis=1)


def test_a_path_through_the_obstacle_is_invalid_and_penalised(env):
    reward, valid, info = env.score(np.stack([straight(0.0), straight(3.0)]))
    x = straight(0.0)[:, 0]
    # Segments of the straight line y=0 that enter the circle of radius 1.5 at 0.
    hits = sum(1 for a, b in itertools.pairwise(x) if b > -1.5 and a < 1.5)
    assert not valid[0] and valid[1]
    np.testing.assert_array_equal(info["collisions"], [hits, 0])
    assert reward[0] == pytest.approx(-8.0 - 10.0 * hits / 49)
    assert reward[1] == pytest.approx(-8.0)
    np.testing.assert_allclose(info["path_length"], [8.0, 8.0])


def test_a_path_with_two_obstacles_counts_each_segment_once():
    env = PlanningEnvironment(obstacles=[(0.0, 0.0, 1.5), (0.5, 0.0, 1.5)])
    _, _, info = env.score(straight(0.0)[None])
    x = straight(0.0)[:, 0]
    hits = sum(1 for a, b in itertools.pairwise(x) if b > -1.5 and a < 2.0)
    assert info["collisions"][0] == hits


def test_shorter_valid_paths_score_higher(env):
    reward, valid, _ = env.score(np.stack([straight(2.0), straight(4.0)]))
    assert valid.all()
    assert reward[0] == pytest.approx(reward[1])  # same length
    bent = np.concatenate([straight(2.0)[:25], straight(4.0)[25:]])
    r_bent, _, _ = env.score(bent[None])
    assert r_bent[0] < reward[0]


def test_segment_that_skips_over_the_obstacle_still_collides(env):
    path = np.array([[-4.0, 0.0], [4.0, 0.0]])  # both ends outside the circle
    _, valid, _ = env.score(path[None])
    assert not valid[0]


def test_leaving_the_workspace_is_invalid(env):
    path = straight(4.9)
    path[10, 1] = 5.5
    _, valid, _ = env.score(path[None])
    assert not valid[0]


def test_spline_starts_at_start_ends_at_goal_and_has_fifty_states(env):
    params = np.random.default_rng(0).uniform(-5, 5, size=(7, 6))
    rollouts = env.evaluate(params)
    assert len(rollouts) == 7
    paths = rollouts.states.to_padded()
    assert paths.shape == (7, 50, 2)
    np.testing.assert_allclose(paths[:, 0], np.tile(env.start, (7, 1)))
    np.testing.assert_allclose(paths[:, -1], np.tile(env.goal, (7, 1)))
    assert env.param_dim == 6
    np.testing.assert_array_equal(env.param_bounds, np.tile([-5, 5], (6, 1)))


def test_batch_equals_one_at_a_time(env):
    params = np.random.default_rng(1).uniform(-5, 5, size=(5, 6))
    batch = env.evaluate(params)
    for i in range(5):
        single = env.evaluate(params[i : i + 1])
        np.testing.assert_allclose(single.states[0], batch.states[i])
        assert single.reward[0] == batch.reward[i]


@pytest.mark.parametrize(
    ("variant", "sides"), [("multimodal", {1, -1}), ("upper", {1}), ("lower", {-1})]
)
def test_demonstrations_are_valid_and_on_the_right_side(variant, sides):
    env = PlanningEnvironment(demos=variant)
    demos = env.demos()
    assert len(demos) == (28 if variant == "multimodal" else 14)
    paths = demos.to_padded()
    assert paths.shape[1:] == (50, 2)
    _, valid, _ = env.score(paths)
    assert valid.all()
    assert set(env.passing_side(paths).tolist()) == sides


def test_demonstrations_are_reproducible():
    a, b = PlanningEnvironment().demos(), PlanningEnvironment().demos()
    np.testing.assert_array_equal(a.states, b.states)


def test_second_obstacle_variant_invalidates_paths_through_it():
    env = make("planning-second-obstacle")
    assert isinstance(env, SecondObstaclePlanningEnvironment)
    assert len(env.obstacles) == 2
    _, cy, _ = env.obstacles[1]
    _, valid, _ = env.score(straight(cy)[None])
    assert not valid[0]
    _, valid_one, _ = PlanningEnvironment().score(straight(cy)[None])
    assert valid_one[0]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"demos": "middle"}, "demos must be"),
        ({"n_states": 1}, "n_states"),
        ({"param_range": (5, -5)}, "param_range"),
        ({"obstacles": [(0, 0, -1)]}, "radius"),
        ({"param_space": "unit", "param_range": (0, 1)}, "param_range applies"),
        ({"param_space": "polar"}, "param_space must be"),
        ({"side_names": ("a", "a")}, "side_names must be two different"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PlanningEnvironment(**kwargs)


def test_params_of_wrong_shape_are_refused(env):
    with pytest.raises(ValueError, match=r"expected \(n, 6\)"):
        env.evaluate(np.zeros((3, 5)))


def test_unit_parameters_map_onto_the_workspace():
    workspace = ((0.3, 0.8), (-0.4, 0.4))
    env = PlanningEnvironment(param_space="unit", workspace=workspace)
    np.testing.assert_array_equal(env.param_bounds, np.tile([0.0, 1.0], (6, 1)))
    corners = np.array([[0, 0, 1, 1, 0.5, 0.25]])
    np.testing.assert_allclose(
        env.control_points(corners), [[[0.3, -0.4], [0.8, 0.4], [0.55, -0.2]]]
    )
    coordinates = PlanningEnvironment(workspace=workspace, param_range=(-1, 1))
    same = coordinates.control_points(env.control_points(corners).reshape(1, 6))
    np.testing.assert_allclose(
        env.paths(corners), coordinates.paths(same.reshape(1, 6))
    )


def test_sides_and_demonstrations_follow_the_start_to_goal_direction():
    # The Franka table's layout: from (0.55, -0.3) to (0.55, 0.3), so "left" is -x.
    env = PlanningEnvironment(
        start=(0.55, -0.3),
        goal=(0.55, 0.3),
        workspace=((0.3, 0.8), (-0.4, 0.4)),
        obstacles=[(0.55, 0.0, 0.1)],
        side_names=("near", "far"),
        n_demos_per_side=5,
    )
    demos = env.demos()
    assert env.modes(demos).tolist() == ["near"] * 5 + ["far"] * 5
    x_at_middle = demos.to_padded()[:, env.n_states // 2, 0]
    assert (x_at_middle[:5] < 0.45).all() and (x_at_middle[5:] > 0.65).all()
    _, valid, _ = env.score(demos.to_padded())
    assert valid.all()


def test_transitions_are_the_paths_step_by_step():

    env = make("planning")
    params = np.random.default_rng(0).uniform(-5, 5, (40, 6))
    rollouts = env.evaluate(params)
    steps = env.transitions(params)
    np.testing.assert_array_equal(steps.observations.states, rollouts.states.states)
    np.testing.assert_allclose([r.sum() for r in steps.rewards], rollouts.reward)
    np.testing.assert_array_equal(steps.terminated, rollouts.valid)
    for observed, actions in zip(steps.observations, steps.actions, strict=True):
        np.testing.assert_allclose(
            observed[0] + np.cumsum(actions, 0), observed[1:], atol=1e-12
        )
