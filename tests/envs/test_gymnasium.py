"""The built-in ``gymnasium`` environment: batched policies, masked sub-environments."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces

from lfbd.envs import GymnasiumEnvironment, NoDemonstrationsError, make
from lfbd.registry import _plugins as plugins
from lfbd.utils._seeding import rollout_seeds


class Countdown(gymnasium.Env):
    """Observation ``[position, steps left]``; ends after a seed-drawn number of
    steps and raises if stepped once more (the masking must spare it)."""

    def __init__(self, discrete: bool = False, finish: str = "terminate"):
        self.observation_space = spaces.Box(-10.0, 10.0, shape=(2,), dtype=np.float64)
        self.action_space = (
            spaces.Discrete(3, start=-1)
            if discrete
            else spaces.Box(-0.5, 0.5, shape=(1,), dtype=np.float64)
        )
        self.finish = finish
        self.ended = False

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.left = int(self.np_random.integers(2, 9))
        self.position = 0.0
        self.ended = False
        return np.array([self.position, self.left], dtype=np.float64), {}

    def step(self, action):
        if self.ended:
            raise RuntimeError("stepped after the episode ended")
        self.position += float(np.asarray(action).reshape(-1)[0])
        self.left -= 1
        self.ended = self.left == 0
        terminated = self.ended and self.finish == "terminate"
        truncated = self.ended and self.finish == "truncate"
        info = {"is_success": self.position > 0} if self.ended else {}
        obs = np.array([self.position, self.left], dtype=np.float64)
        return obs, 1.0, terminated, truncated, info


gymnasium.register("LfbdCountdown-v0", entry_point=Countdown)


def params_for(env, n, seed=0):
    low, high = env.param_bounds.T
    return np.random.default_rng(seed).uniform(low, high, size=(n, env.param_dim))


def one_at_a_time(env: GymnasiumEnvironment, params, seeds):
    """The reference: one gymnasium env, one policy, one step at a time."""
    rewards, lengths, finals = [], [], []
    single = gymnasium.make(env.id, max_episode_steps=env.max_steps, **env.env_kwargs)
    for theta, seed in zip(params, seeds, strict=True):
        layers = env.policy.unpack(theta[None])
        obs, _ = single.reset(seed=int(seed))
        total, steps = 0.0, 0
        for _ in range(env.max_steps):
            action = env.actions(layers, np.asarray(obs)[None])[0]
            obs, reward, term, trunc, _ = single.step(action)
            total, steps = total + reward, steps + 1
            if term or trunc:
                break
        rewards.append(total)
        lengths.append(steps + 1)
        finals.append(np.asarray(obs, dtype=np.float64)[env.state_indices])
    return np.array(rewards), np.array(lengths), np.array(finals)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"id": "MountainCarContinuous-v0", "max_steps": 120, "state": [0, 1]},
        {"id": "CartPole-v1", "policy": {"name": "linear"}, "max_steps": 80},
        {"id": "Pendulum-v1", "policy": {"hidden": [4, 4]}, "max_steps": 30},
    ],
)
def test_batched_rollouts_equal_a_one_at_a_time_loop(kwargs):
    env = make("gymnasium", **kwargs)
    params, seeds = params_for(env, 12), rollout_seeds(3, 0, 12)
    rollouts = env.evaluate(params, seeds)
    rewards, lengths, finals = one_at_a_time(env, params, seeds)
    np.testing.assert_allclose(rollouts.reward, rewards)
    np.testing.assert_array_equal(rollouts.states.lengths, lengths)
    last = np.array([trajectory[-1] for trajectory in rollouts.states])
    np.testing.assert_allclose(last, finals)


def test_finished_sub_environments_are_masked_not_stepped_or_reset():
    env = make("gymnasium", id="LfbdCountdown-v0", max_steps=50)
    rollouts = env.evaluate(params_for(env, 16), rollout_seeds(0, 0, 16))
    steps = rollouts.info["steps"]
    assert len(set(steps.tolist())) > 1  # episodes of different lengths in one batch
    np.testing.assert_array_equal(rollouts.states.lengths, steps + 1)
    np.testing.assert_array_equal(rollouts.reward, steps)  # 1 per step taken
    # The state counts down to 0 and then stops: nothing after the episode's end.
    for trajectory in rollouts.states:
        assert trajectory[-1, 1] == 0 and np.all(np.diff(trajectory[:, 1]) == -1)
    assert rollouts.valid.all() and rollouts.info["terminated"].all()


def test_a_rollout_depends_on_its_own_seed_only():
    env = make("gymnasium", id="LfbdCountdown-v0")
    params, seeds = params_for(env, 10), rollout_seeds(5, 0, 10)
    whole = env.evaluate(params, seeds)
    part = env.evaluate(params[3:7], seeds[3:7])
    np.testing.assert_array_equal(part.info["steps"], whole.info["steps"][3:7])
    other = env.evaluate(params[3:7], rollout_seeds(6, 0, 4))
    assert not np.array_equal(other.info["steps"], part.info["steps"])


def test_box_actions_are_rescaled_to_the_action_bounds():
    env = make("gymnasium", id="LfbdCountdown-v0", policy={"name": "linear"})
    params = np.zeros((2, env.param_dim))
    params[:, -1] = [20.0, -20.0]  # output bias: tanh saturates at +1 / -1
    actions = env.actions(env.policy.unpack(params), np.zeros((2, 2)))
    np.testing.assert_allclose(actions, [[0.5], [-0.5]])


def test_discrete_actions_take_the_largest_output_from_start():
    env = make("gymnasium", id="LfbdCountdown-v0", env_kwargs={"discrete": True})
    assert env.policy.layer_sizes[-1] == 3
    params = np.zeros((3, env.param_dim))
    for i in range(3):
        params[i, env.param_dim - 3 + i] = 1.0  # output bias i wins
    actions = env.actions(env.policy.unpack(params), np.zeros((3, 2)))
    np.testing.assert_array_equal(actions, [-1, 0, 1])


def test_observations_are_normalised_into_the_policy_but_states_stay_raw():
    env = make("gymnasium", id="LfbdCountdown-v0", state=[1])
    rollouts = env.evaluate(params_for(env, 3), rollout_seeds(0, 0, 3))
    assert env.state_dim == 1 and rollouts.states.states.max() > 1  # raw steps left
    np.testing.assert_allclose(env._obs_scale, [0.1, 0.1])


@pytest.mark.parametrize(
    ("finish", "success", "expected"),
    [
        ("terminate", "terminated", lambda r: r.info["terminated"]),
        ("truncate", "terminated", lambda r: np.zeros(len(r), bool)),
        ("truncate", {"reward_at_least": 5}, lambda r: r.reward >= 5),
        ("truncate", {"info_key": "is_success"}, None),
    ],
)
def test_success_criteria(finish, success, expected):
    env = make(
        "gymnasium",
        id="LfbdCountdown-v0",
        success=success,
        env_kwargs={"finish": finish},
    )
    rollouts = env.evaluate(params_for(env, 20), rollout_seeds(1, 0, 20))
    if expected is None:  # position > 0 at the end
        expected_valid = np.array([t[-1, 0] > 0 for t in rollouts.states])
    else:
        expected_valid = expected(rollouts)
    np.testing.assert_array_equal(rollouts.valid, expected_valid)
    assert 0 < rollouts.valid.sum() < 20 or success == "terminated"


def test_max_steps_cuts_episodes():
    env = make("gymnasium", id="MountainCarContinuous-v0", max_steps=25)
    rollouts = env.evaluate(params_for(env, 4), rollout_seeds(0, 0, 4))
    np.testing.assert_array_equal(rollouts.states.lengths, 26)
    assert not rollouts.valid.any()


def test_the_policy_layout_sets_the_parameter_count_and_bounds():
    env = make(
        "gymnasium",
        id="MountainCarContinuous-v0",
        policy={"hidden": [8], "bounds": [-3, 3]},
    )
    assert env.param_dim == 2 * 8 + 8 + 8 * 1 + 1
    np.testing.assert_array_equal(env.param_bounds, np.tile([-3.0, 3.0], (33, 1)))
    linear = make("gymnasium", id="CartPole-v1", policy={"name": "linear"})
    assert linear.param_dim == 4 * 2 + 2


def test_it_ships_no_demonstrations():
    env = make("gymnasium", id="CartPole-v1")
    with pytest.raises(NoDemonstrationsError, match=r"demos: \{path"):
        env.demos()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"id": "NoSuchEnv-v0"}, "id = 'NoSuchEnv-v0': gymnasium cannot make it"),
        ({"id": "CartPole-v1", "state": [7]}, r"state = \[7\] must pick indices"),
        (
            {"id": "CartPole-v1", "policy": {"name": "mlp", "hiden": [8]}},
            "policy = .*hiden: Extra inputs are not permitted",
        ),
        (
            {"id": "CartPole-v1", "policy": {"bounds": [1, -1]}},
            "must have low < high",
        ),
        ({"id": "CartPole-v1", "success": "sometimes"}, "success = 'sometimes'"),
        ({"id": "Blackjack-v1"}, "only 1-D Box observations"),
        ({"id": "lfbd_no_such_module:X-v0"}, "a config never makes lfbd import"),
    ],
)
def test_bad_settings_get_one_sentence(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make("gymnasium", **kwargs)


def test_a_module_id_works_once_the_module_is_imported():
    env = make("gymnasium", id=f"{__name__}:LfbdCountdown-v0")
    assert env.param_dim == make("gymnasium", id="LfbdCountdown-v0").param_dim


def test_config_values_are_checked_before_the_environment_is_built():
    factory = plugins.load("environments", "gymnasium")
    with pytest.raises(plugins.PluginParameterError, match=r"environment\.max_steps"):
        plugins.check_kwargs(
            "environments",
            "gymnasium",
            factory,
            {"id": "CartPole-v1", "max_steps": 0},
            where="environment",
        )


def test_render_frames_gives_rgb_images():
    env = make("gymnasium", id="CartPole-v1", max_steps=5)
    frames = env.render_frames(params_for(env, 1)[0])
    assert 2 <= len(frames) <= 6
    assert frames[0].ndim == 3 and frames[0].shape[2] == 3
    assert frames[0].dtype == np.uint8


# -- in a run -----------------------------------------------------------------------


def countdown_config(tmp_path, **changes):
    """A small run on the stochastic countdown, with demos written to tmp_path."""
    rng = np.random.default_rng(0)
    demos = {}
    for i in range(6):
        steps = int(rng.integers(3, 9))
        position = np.cumsum(rng.uniform(-0.5, 0.5, steps + 1))
        demos[f"d{i}"] = np.stack([position, np.arange(steps, -1, -1.0)], axis=1)
    np.savez(tmp_path / "demos.npz", **demos)
    config = {
        "name": "countdown",
        "seed": 3,
        "evaluations": 600,
        "initial_samples": 200,
        "batch_size": 100,
        "environment": {"name": "gymnasium", "id": "LfbdCountdown-v0"},
        "demos": {"path": str(tmp_path / "demos.npz")},
        "encoder": {"name": "gmm-topm", "n_components": 4, "m": 2},
        "emitters": [{"name": "gaussian", "sigma": 0.3}],
    }
    config.update(changes)
    return config


def test_a_run_re_simulates_each_elite_with_its_own_rollout_seed(tmp_path):
    import lfbd

    result = lfbd.run(countdown_config(tmp_path), out=tmp_path / "run", progress=False)
    loaded = lfbd.load_run(tmp_path / "run")
    data = loaded.archive.data()
    assert len(set(data["rollout_seed"].tolist())) == len(loaded.archive)
    again = loaded.encoder.encode(loaded.valid_trajectories())
    np.testing.assert_array_equal(again, data["measures"][data["valid"]])
    assert result.summary["valid_solutions"] > 0


def test_a_run_without_demos_says_to_give_them(tmp_path):
    import lfbd

    config = countdown_config(tmp_path)
    del config["demos"]
    with pytest.raises(NoDemonstrationsError, match="ships no demonstrations"):
        lfbd.run(config, out=tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
@pytest.mark.xdist_group("ray")
def test_ray_workers_give_the_archive_of_a_local_run(ray_session, tmp_path):
    import lfbd
    from tests.helpers import assert_same_archive

    # MountainCar starts at a seed-drawn position; the workers know its id.
    environment = {"name": "gymnasium", "id": "MountainCarContinuous-v0"}
    changes = {"environment": {**environment, "max_steps": 40}}
    local = lfbd.run(countdown_config(tmp_path, **changes), save=False, progress=False)
    ray_config = countdown_config(
        tmp_path, evaluator={"name": "ray", "workers": 2, "chunk_size": 37}, **changes
    )
    on_ray = lfbd.run(ray_config, save=False, progress=False)
    assert_same_archive(local, on_ray)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"id": "CartPole-v1", "policy": {"name": "linear"}, "max_steps": 80},
        {"id": "Pendulum-v1", "policy": {"hidden": [4, 4]}, "max_steps": 30},
    ],
)
def test_transitions_replay_the_same_episodes_step_by_step(kwargs):
    env = make("gymnasium", **kwargs)
    params, seeds = params_for(env, 8), rollout_seeds(3, 0, 8)
    rollouts = env.evaluate(params, seeds)
    steps = env.transitions(params, seeds)
    np.testing.assert_array_equal(steps.actions.lengths, rollouts.info["steps"])
    np.testing.assert_allclose([r.sum() for r in steps.rewards], rollouts.reward)
    np.testing.assert_array_equal(steps.terminated, rollouts.info["terminated"])
    for observed, states in zip(steps.observations, rollouts.states, strict=True):
        np.testing.assert_allclose(observed[:, env.state_indices], states)
    # Replaying the recorded actions in a fresh environment gives the observations.
    single = gymnasium.make(env.id, max_episode_steps=env.max_steps)
    observation, _ = single.reset(seed=int(seeds[0]))
    for t, action in enumerate(steps.actions[0]):
        if isinstance(single.action_space, spaces.Discrete):
            action = int(action[0])
        observation, *_ = single.step(action)
        np.testing.assert_allclose(observation, steps.observations[0][t + 1], atol=1e-6)


def test_a_reset_seed_starts_every_episode_the_same_whatever_its_seed():
    env = make("gymnasium", id="Pendulum-v1", max_steps=5, reset_seed=3)
    params = np.repeat(params_for(env, 1), 4, axis=0)
    rollouts = env.evaluate(params, rollout_seeds(0, 0, 4))
    first = rollouts.states[0]
    for states in rollouts.states:
        np.testing.assert_array_equal(states, first)
    single = gymnasium.make("Pendulum-v1")
    np.testing.assert_allclose(first[0], single.reset(seed=3)[0])


def test_modes_are_the_sign_of_a_final_state_coordinate():
    env = make(
        "gymnasium",
        id="Pendulum-v1",
        max_steps=5,
        state=[0, 1],
        modes={"state": 1, "positive": "left", "negative": "right"},
    )
    rollouts = env.evaluate(params_for(env, 10), rollout_seeds(0, 0, 10))
    labels = env.modes(rollouts.states)
    finals = np.array([states[-1, 1] for states in rollouts.states])
    np.testing.assert_array_equal(labels == "left", finals > 0)
    assert make("gymnasium", id="Pendulum-v1").modes(rollouts.states) is None
    with pytest.raises(ValueError, match=r"modes\.state = 2 must pick one of the 2"):
        make(
            "gymnasium",
            id="Pendulum-v1",
            state=[0, 1],
            modes={"state": 2, "positive": "a", "negative": "b"},
        )


def test_success_at_least_compares_the_last_steps_info_entry():
    pytest.importorskip("mujoco")
    env = make(
        "gymnasium",
        id="Reacher-v5",
        max_steps=10,
        reset_seed=0,
        success={"info_key": "reward_dist", "at_least": -0.15},
    )
    params = params_for(env, 12)
    rollouts = env.evaluate(params)
    steps = env.transitions(params)
    distance = np.array([np.linalg.norm(o[-1, 8:10]) for o in steps.observations])
    np.testing.assert_array_equal(rollouts.valid, distance <= 0.15)
    assert 0 < rollouts.valid.sum() < 12  # the threshold splits this batch


def test_a_rollout_buffer_beyond_the_memory_is_one_sentence(monkeypatch):
    """``max_steps`` sizes the states buffer of a batch: a shared config's huge one
    is refused before anything is allocated."""
    from lfbd.utils._memory import MemoryBudgetError

    monkeypatch.setattr("lfbd.utils._memory.available_memory", lambda: 2**30)
    env = make("gymnasium", id="LfbdCountdown-v0", max_steps=10**9)
    params = np.zeros((4, env.param_dim))
    with pytest.raises(MemoryBudgetError, match=r"max_steps = 1000000000: 4 rollouts"):
        env.evaluate(params)
