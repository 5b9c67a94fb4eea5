"""The ``franka`` environment on real PyBullet (DIRECT mode)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import lfbd
from lfbd import testing
from lfbd.envs import EnvironmentSpec
from lfbd.registry import _plugins as plugins
from lfbd.trajectories import TrajectoryBatch
from lfbd_franka import FrankaEnvironment
from lfbd_franka._scene import TABLE_TOP

SMALL = {"n_demos": 6, "n_waypoints": 40}


@pytest.fixture(scope="module")
def env():
    return FrankaEnvironment(**SMALL)


@testing.parametrize_with_checks(
    [testing.environment_checks(EnvironmentSpec("franka", SMALL), n=8)]
)
def test_franka_conforms(check):
    check()


def test_found_through_its_entry_point_only():
    assert plugins.load("environments", "franka") is FrankaEnvironment
    assert plugins.available("environments")["franka"].startswith("lfbd-franka")


def test_ik_reaches_a_known_point(env):
    env.scene.home()
    target = (0.5, 0.2, TABLE_TOP + 0.1)
    for _ in range(3):  # warm-started: each call starts from the last solution
        env.scene.set_joints(env.scene.ik(target))
    np.testing.assert_allclose(env.scene.tool_position(), target, atol=0.005)


def straight(env, offset_x, n=40):
    y = np.linspace(env.start[1], env.goal[1], n)
    x = env.start[0] + offset_x * np.sin(np.linspace(0, np.pi, n))
    return np.stack([x, y], axis=1)


def test_a_path_through_the_cube_is_invalid_one_around_it_valid(env):
    through, around_far, around_near = (straight(env, dx) for dx in (0.0, 0.22, -0.22))
    valid = env.validate_states(
        TrajectoryBatch.from_list([through, around_far, around_near])
    )
    np.testing.assert_array_equal(valid, [False, True, True])
    outcome = env.follow(through)
    assert outcome["touching"].any()
    assert env.modes(TrajectoryBatch.from_list([around_far, around_near])).tolist() == [
        "far",
        "near",
    ]


def test_the_demonstrations_are_valid_varied_and_on_both_sides():
    env = FrankaEnvironment(n_waypoints=40)  # the paper's 140 demonstrations
    demos = env.demos()
    assert len(demos) == 140
    assert demos.lengths.min() >= 240 and demos.lengths.max() <= 726
    assert demos.lengths.max() - demos.lengths.min() > 300
    labels, counts = np.unique(env.modes(demos), return_counts=True)
    assert labels.tolist() == ["far", "near"] and counts.tolist() == [70, 70]
    some = TrajectoryBatch.from_list([demos[i] for i in (0, 1, 70, 139)])
    assert env.validate_states(some).all()


def test_both_fidelity_levels_follow_the_path(env):
    path = straight(env, 0.22)  # around the cube: nothing blocks the arm
    kinematic = env.follow(path)
    dynamic = FrankaEnvironment(**SMALL, fidelity="dynamic", substeps=20).follow(path)
    assert not kinematic["touching"].any() and not dynamic["touching"].any()
    # Position control lags behind the IK targets, but stays near them.
    gap = np.abs(kinematic["states"] - dynamic["states"]).max()
    assert 0 < gap < 0.05
    assert dynamic["errors"].max() > kinematic["errors"].max()


def test_the_cube_blocks_the_dynamic_arm(env):
    dynamic = FrankaEnvironment(**SMALL, fidelity="dynamic", substeps=20)
    outcome = dynamic.follow(straight(env, 0.0))  # straight through the cube
    assert outcome["touching"].any() and outcome["errors"].max() > 0.05


def test_bad_settings_get_one_sentence():
    with pytest.raises(ValueError, match="fidelity must be"):
        FrankaEnvironment(fidelity="fast")
    with pytest.raises(ValueError, match="workspace low must be < high"):
        FrankaEnvironment(workspace=((0.8, 0.3), (-0.4, 0.4)))


def test_render_gives_a_non_blank_image_and_several_frames(env):
    frames = env.render_frames(np.full(6, 0.5))
    assert len(frames) > 3
    image = frames[0]
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    assert image.std() > 10  # not a blank frame


@pytest.mark.slow
def test_a_small_run_finds_valid_elites_on_both_sides(tmp_path):
    result = lfbd.run(
        "franka-multimodal",
        overrides={
            "evaluations": 1500,
            "initial_samples": 1000,
            "batch_size": 250,
            "environment.n_waypoints": 40,
            "environment.n_demos": 20,
            "encoder.n_components": 8,
        },
        out=tmp_path / "run",
        progress=False,
    )
    modes = result.summary["analysis"]["modes"]["valid_elites"]
    assert modes.get("far", 0) > 0 and modes.get("near", 0) > 0
    from lfbd.cli._main import main

    assert main(["render", str(tmp_path / "run"), "--elite", "0", "--valid-only"]) == 0
    gifs = list((tmp_path / "run").glob("*.gif"))
    assert gifs and gifs[0].stat().st_size > 10_000


@pytest.mark.slow
def test_the_toy_to_robot_transfer_at_a_small_budget(tmp_path, capsys):
    """App. A.6: train on the planning toy in the arm's workspace, re-simulate the
    archive on the arm, at the end of the run and with `lfbd search`."""
    from lfbd.cli._main import main

    out = tmp_path / "transfer"
    # Where the time goes: every elite re-simulated on the arm, twice (at the end
    # and by `lfbd search`), the arm's demonstrations (each checked on the arm) and
    # the mixture's fit. Fewer elites, 20 demonstrations and 8 components: 16 s
    # where the experiment's own 140 and 25 took 70 s.
    small = [
        "evaluations=600",
        "initial_samples=400",
        "batch_size=100",
        "demos.environment={name: franka, n_demos: 20}",
        "encoder.n_components=8",
    ]
    result = lfbd.run("planning-franka-workspace", overrides=small, out=out)
    figures = result.summary["constraints"]["franka"]
    assert figures["elites"] == len(result.archive)
    assert 0 < figures["valid_in_both"] <= figures["valid_solutions"]
    # The toy's parameters mean on the arm what they mean on the toy.
    data = result.archive.data()
    arm = FrankaEnvironment()
    np.testing.assert_allclose(
        arm.control_points(data["solution"]),
        result.environment.control_points(data["solution"]),
    )
    assert (
        result.environment.modes(result.demos).tolist()
        == arm.modes(result.demos).tolist()
    )
    capsys.readouterr()
    assert main(["search", str(out), "--constraint", "franka-multimodal"]) == 0
    assert f"{figures['valid_solutions']} elites; wrote" in capsys.readouterr().out
    by_command = pd.read_csv(out / "search" / "constraint-franka-multimodal.csv")
    at_the_end = pd.read_csv(out / "search" / "constraint-franka.csv")
    pd.testing.assert_frame_equal(by_command, at_the_end)
    assert (out / "search" / "constraint-franka-side-by-side.png").is_file()


def test_transitions_replay_the_arm_waypoint_by_waypoint(env):
    params = np.random.default_rng(3).uniform(0, 1, (4, env.param_dim))
    rollouts = env.evaluate(params)
    steps = env.transitions(params)
    np.testing.assert_allclose([r.sum() for r in steps.rewards], rollouts.reward)
    np.testing.assert_array_equal(steps.terminated, rollouts.valid)
    for observed, actions, states in zip(
        steps.observations, steps.actions, rollouts.states, strict=True
    ):
        np.testing.assert_array_equal(observed[:, :2], states)
        np.testing.assert_array_equal(actions, observed[1:, 2:])  # the next joints
