"""Any registered gymnasium environment with a Box observation, driven by a batch of
feed-forward policies (built-in environment ``gymnasium``).

A batch of ``n`` policies runs as ``n`` sub-environments of one
`MaskedSyncVectorEnv`: every step takes all ``n``
actions from one batched forward pass of the policies
([`lfbd.envs.BatchedMLP`][lfbd.envs.BatchedMLP]), and a sub-environment whose
episode has ended is masked out, neither stepped nor reset, until the whole batch is
done. Rollout ``i`` resets its sub-environment with seed ``seeds[i]``, so a rollout does
not depend on the batch it is part of, and an archive does not depend on how batches are
split among workers.

Needs the ``gymnasium`` package (``pip install lfbd[gymnasium]``).
"""

from __future__ import annotations

import sys
from collections import OrderedDict
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, TypeAdapter, with_config
from typing_extensions import NotRequired, TypedDict

from lfbd.envs._base import Environment, Rollouts, Transitions
from lfbd.envs._masked_vector import MaskedSyncVectorEnv
from lfbd.envs._policies import BatchedMLP
from lfbd.errors import MissingExtraError
from lfbd.registry import _plugins as plugins
from lfbd.registry._constraints import Forwarded
from lfbd.trajectories import TrajectoryBatch
from lfbd.utils._memory import check_allocation


@with_config(ConfigDict(extra="forbid"))
class PolicyConfig(TypedDict, total=False):
    """The ``policy`` section: ``{name: mlp, hidden: [8], bounds: [-1, 1]}``.

    ``name`` is ``mlp`` (tanh hidden layers of the widths in ``hidden``) or ``linear``
    (no hidden layer); ``bounds`` is the ``(low, high)`` range of every weight and
    bias the emitters search in.
    """

    name: Literal["mlp", "linear"]
    hidden: list[Annotated[int, Field(gt=0)]]
    bounds: tuple[float, float]


@with_config(ConfigDict(extra="forbid"))
class RewardAtLeast(TypedDict):
    """``success: {reward_at_least: X}``: the episode's total reward is at least X."""

    reward_at_least: float


@with_config(ConfigDict(extra="forbid"))
class InfoKey(TypedDict):
    """``success: {info_key: is_success}``: the ``info`` entry of the episode's last
    step is true; with ``at_least: X`` (``{info_key: reward_dist, at_least: -0.01}``),
    it is at least X."""

    info_key: str
    at_least: NotRequired[float]


@with_config(ConfigDict(extra="forbid"))
class ModesBySign(TypedDict):
    """``modes: {state: 3, positive: elbow-up, negative: elbow-down}``: an
    episode's mode is ``positive`` when state coordinate ``state`` (an index into
    the ``state`` list) ends the episode above ``threshold`` (default 0), else
    ``negative``."""

    state: Annotated[int, Field(ge=0)]
    positive: str
    negative: str
    threshold: NotRequired[float]


#: When a rollout counts as a solution (``valid``).
SuccessCriterion = Literal["terminated"] | RewardAtLeast | InfoKey

_POLICY = TypeAdapter(PolicyConfig)
_SUCCESS: TypeAdapter[Any] = TypeAdapter(SuccessCriterion)
_MODES: TypeAdapter[Any] = TypeAdapter(ModesBySign)
_DEFAULT_POLICY: PolicyConfig = {"name": "mlp", "hidden": [8], "bounds": (-1.0, 1.0)}


def _validated(adapter: TypeAdapter[Any], value: Any, field: str) -> Any:
    return plugins.validated(adapter, value, f"environment gymnasium: {field}", field)


def _policy_config(policy: PolicyConfig | None) -> dict[str, Any]:
    """The policy section with its defaults filled in (a linear policy has no
    hidden layer)."""
    config: dict[str, Any] = dict(_DEFAULT_POLICY)
    config.update(_validated(_POLICY, policy or {}, "policy"))
    if config["name"] == "linear":
        config["hidden"] = []
    low, high = config["bounds"]
    if not low < high:
        raise ValueError(
            f"environment gymnasium: policy.bounds = [{low}, {high}] must have "
            "low < high."
        )
    return config


class GymnasiumEnvironment(Environment):
    """A gymnasium environment as an lfbd environment: ``n`` policies, ``n`` episodes.

    The policy maps the observation (each bounded coordinate rescaled to ``[-1, 1]``
    when ``normalize_observations``) to an action: for a ``Box`` action space the
    ``tanh`` outputs in ``[-1, 1]`` are rescaled to the action bounds (used as they
    are where a bound is infinite); for ``Discrete`` the largest output picks the
    action. A rollout is one episode from ``reset(seed=seeds[i])`` until it
    terminates, is truncated, or ``max_steps`` steps have passed; its state
    trajectory is the chosen observation coordinates, initial observation included,
    so trajectory ``i`` is ``(steps_i + 1, len(state))``.

    Gymnasium environments ship no demonstrations: give them with the config's
    ``demos: {path: ...}``, in the units of the raw observations.

    Args:
        id: A registered gymnasium id, e.g. ``MountainCarContinuous-v0``. The
            ``module:Id`` form is accepted only when ``module`` is already imported:
            a config never makes lfbd import code.
        policy: ``{name: mlp | linear, hidden: [widths], bounds: [low, high]}``
            ([`PolicyConfig`][lfbd.envs._gymnasium.PolicyConfig]); default ``{name: mlp,
            hidden: [8],
            bounds: [-1, 1]}``; keys left out keep their defaults.
        max_steps: Longest episode, in steps (also passed to ``gymnasium.make`` as
            ``max_episode_steps``).
        state: Indices of the observation coordinates that form the state; default
            all.
        success: When a rollout is valid: ``terminated`` (the episode terminated
            within ``max_steps``, the default), ``{reward_at_least: X}`` or
            ``{info_key: name}`` (``{info_key: name, at_least: X}``).
        reset_seed: Start every episode from ``reset(seed=reset_seed)``: the same
            start, and in a task with a random goal the same goal (Reacher's
            target), whatever the rollout seed. Default: each rollout's own seed.
        modes: Label each episode by the sign of one final state coordinate
            ([`ModesBySign`][lfbd.envs._gymnasium.ModesBySign]), so that the
            analysis counts elites per mode; default no labels.
        env_kwargs: Keyword arguments of ``gymnasium.make``. A string in them that
            names a module, class or function (``"pkg.module.Attr"``: highway-env
            imports its ``other_vehicles_type``) is refused in a config unless
            ``--allow-import-targets``
            (`Forwarded`).
        normalize_observations: Rescale bounded observation coordinates to
            ``[-1, 1]`` before the policy sees them.
        qd_score_offset: A lower bound on the episode reward, for the QD score.

    Attributes:
        info: each rollout's ``steps`` (int) and ``terminated`` (bool).
    """

    def __init__(
        self,
        id: str,
        *,
        policy: PolicyConfig | None = None,
        max_steps: Annotated[int, Field(gt=0)] = 200,
        state: list[Annotated[int, Field(ge=0)]] | None = None,
        success: SuccessCriterion = "terminated",
        reset_seed: Annotated[int, Field(ge=0)] | None = None,
        modes: ModesBySign | None = None,
        env_kwargs: Forwarded[dict[str, Any]] | None = None,
        normalize_observations: bool = True,
        qd_score_offset: float = 0.0,
    ) -> None:
        MissingExtraError.unless_installed(
            "gymnasium", "environment gymnasium", "gymnasium"
        )
        import gymnasium

        module = id.split(":", 1)[0] if ":" in id else None
        if module is not None and module not in sys.modules:
            raise ValueError(
                f"environment gymnasium: id = {id!r} would make gymnasium import the "
                f"module {module!r}, and a config never makes lfbd import code. Use "
                "an id registered by an installed package, or import the module "
                "yourself before building the environment."
            )
        self.id = id
        self.max_steps = int(max_steps)
        self.env_kwargs = dict(env_kwargs or {})
        self.success = _validated(_SUCCESS, success, "success")
        self.reset_seed = reset_seed
        self.mode_rule = None if modes is None else _validated(_MODES, modes, "modes")
        self.qd_score_offset = float(qd_score_offset)
        policy_config = _policy_config(policy)
        low, high = policy_config["bounds"]

        probe = self._make_one()
        observation_space, action_space = probe.observation_space, probe.action_space
        probe.close()
        spaces = gymnasium.spaces
        if not (
            isinstance(observation_space, spaces.Box)
            and len(observation_space.shape) == 1
        ):
            raise ValueError(
                f"environment gymnasium: {id!r} observes {observation_space}; only "
                "1-D Box observations are supported (flatten others with a wrapper)."
            )
        obs_dim = observation_space.shape[0]
        self.state_indices = np.arange(obs_dim) if state is None else np.array(state)
        if self.state_indices.size == 0 or self.state_indices.max() >= obs_dim:
            raise ValueError(
                f"environment gymnasium: state = {state} must pick indices of the "
                f"{obs_dim} observation coordinates of {id!r}."
            )
        self.state_dim = len(self.state_indices)
        self.state_labels = tuple(f"observation {j}" for j in self.state_indices)
        if self.mode_rule is not None and self.mode_rule["state"] >= self.state_dim:
            raise ValueError(
                f"environment gymnasium: modes.state = {self.mode_rule['state']} must "
                f"pick one of the {self.state_dim} state coordinates."
            )

        self._scale_observations(observation_space, normalize_observations)
        n_outputs, squash = self._map_actions(action_space)
        self.policy = BatchedMLP(
            (obs_dim, *policy_config["hidden"], n_outputs), squash_output=squash
        )
        self.policy_config = policy_config
        self.param_dim = self.policy.param_dim
        self.param_bounds = np.tile([float(low), float(high)], (self.param_dim, 1))
        self._vector_envs: OrderedDict[int, MaskedSyncVectorEnv] = OrderedDict()

    def _scale_observations(self, observation_space: Any, normalize: bool) -> None:
        """The centre and scale that take each bounded observation coordinate to
        ``[-1, 1]`` (none when not ``normalize``)."""
        obs_dim = observation_space.shape[0]
        obs_low = np.asarray(observation_space.low, dtype=np.float64)
        obs_high = np.asarray(observation_space.high, dtype=np.float64)
        bounded = np.isfinite(obs_low) & np.isfinite(obs_high) & (obs_high > obs_low)
        if not normalize:
            bounded[:] = False
        self._obs_center = np.zeros(obs_dim)
        self._obs_scale = np.ones(obs_dim)
        self._obs_center[bounded] = (obs_low[bounded] + obs_high[bounded]) / 2
        self._obs_scale[bounded] = 2 / (obs_high[bounded] - obs_low[bounded])

    def _map_actions(self, action_space: Any) -> tuple[int, bool]:
        """``(policy outputs, tanh-squashed)`` for ``action_space``, and how outputs
        become actions (a Box's centre and half-width, or a Discrete's start)."""
        import gymnasium

        spaces = gymnasium.spaces
        self._discrete_start: int | None
        if isinstance(action_space, spaces.Discrete):
            self._discrete_start = int(action_space.start)
            return int(action_space.n), False
        elif isinstance(action_space, spaces.Box) and len(action_space.shape) == 1:
            self._discrete_start = None
            n_outputs = action_space.shape[0]
            act_low = np.asarray(action_space.low, dtype=np.float64)
            act_high = np.asarray(action_space.high, dtype=np.float64)
            finite = np.isfinite(act_low) & np.isfinite(act_high)
            self._act_center = np.zeros(n_outputs)
            self._act_half = np.ones(n_outputs)
            self._act_center[finite] = (act_low[finite] + act_high[finite]) / 2
            self._act_half[finite] = (act_high[finite] - act_low[finite]) / 2
            self._act_dtype = action_space.dtype
            return n_outputs, True
        raise ValueError(
            f"environment gymnasium: {self.id!r} acts in {action_space}; only 1-D Box "
            "and Discrete action spaces are supported."
        )

    # -- gymnasium -------------------------------------------------------------

    def _make_one(self, **extra: Any) -> Any:
        import gymnasium

        try:
            return gymnasium.make(
                self.id, max_episode_steps=self.max_steps, **self.env_kwargs, **extra
            )
        except ModuleNotFoundError as error:  # imported lazily, past gymnasium's check
            if (error.name or "").split(".")[0] != "mujoco":
                raise
            raise MissingExtraError(
                f"environment gymnasium: id = {self.id!r}", "MuJoCo", "mujoco"
            ) from None
        except gymnasium.error.DependencyNotInstalled as error:
            if "mujoco" in str(error).lower():
                raise MissingExtraError(
                    f"environment gymnasium: id = {self.id!r}", "MuJoCo", "mujoco"
                ) from None
            raise ValueError(
                f"environment gymnasium: id = {self.id!r} needs a package that is "
                f"not installed ({error})."
            ) from None
        except gymnasium.error.Error as error:  # an unknown id
            raise ValueError(
                f"environment gymnasium: id = {self.id!r}: gymnasium cannot make it "
                f"({error})."
            ) from None
        except TypeError as error:  # a keyword the environment does not take
            keys = sorted(self.env_kwargs)
            raise ValueError(
                f"environment gymnasium: env_kwargs = {keys}: {self.id!r} does not "
                f"take them ({str(error).split(' was raised from')[0]})."
            ) from None

    def _vector_env(self, n: int) -> MaskedSyncVectorEnv:
        """The cached vector environment of ``n`` sub-environments (a run uses a
        few batch sizes; the least recently used of more than four is closed)."""
        if n in self._vector_envs:
            self._vector_envs.move_to_end(n)
            return self._vector_envs[n]
        vector_env = MaskedSyncVectorEnv(self._make_one, n)
        self._vector_envs[n] = vector_env
        if len(self._vector_envs) > 4:
            _, oldest = self._vector_envs.popitem(last=False)
            oldest.close()
        return vector_env

    def actions(
        self, layers: list[tuple[np.ndarray, np.ndarray]], observations: np.ndarray
    ) -> np.ndarray:
        """Actions ``(n, action_dim)`` (Box) or ``(n,)`` ints (Discrete) of ``n``
        policies ([`BatchedMLP.unpack()`][lfbd.envs.BatchedMLP.unpack]) on ``(n,
        obs_dim)`` observations."""
        inputs = (np.asarray(observations, dtype=np.float64) - self._obs_center) * (
            self._obs_scale
        )
        outputs = self.policy.forward(layers, inputs)
        if self._discrete_start is not None:
            return np.argmax(outputs, axis=1) + self._discrete_start
        return (self._act_center + self._act_half * outputs).astype(self._act_dtype)

    # -- Environment ------------------------------------------------------------

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        """Runs one episode per ``(n, param_dim)`` policy, episode ``i`` from
        ``reset(seed=seeds[i])``."""
        return self._episodes(params, seeds, record=False)[0]

    def transitions(
        self, params: np.ndarray, seeds: np.ndarray | None = None
    ) -> Transitions:
        """The same episodes as `evaluate()`, step by step: the full observations
        (not only ``state_indices``), the actions the policies took (a Discrete
        action as one column), the rewards, and whether each episode terminated
        (rather than being truncated at ``max_steps`` or by the environment)."""
        recorded = self._episodes(params, seeds, record=True)[1]
        assert recorded is not None
        return recorded

    def _episodes(
        self, params: np.ndarray, seeds: np.ndarray | None, *, record: bool
    ) -> tuple[Rollouts, Transitions | None]:
        """Rolls the episodes out; with ``record``, also keeps every step."""
        params = self.check_params(params)
        n = len(params)
        if n == 0:
            return self._no_rollouts(), None
        vector_env = self._vector_env(n)
        layers = self.policy.unpack(params)
        if self.reset_seed is not None:
            reset_seeds: list[int | None] = [self.reset_seed] * n
        else:
            reset_seeds = [None] * n if seeds is None else [int(s) for s in seeds]
        check_allocation(
            8 * (self.max_steps + 1) * n * self.state_dim * (3 if record else 1),
            f"max_steps = {self.max_steps}: {n} rollouts",
        )
        observations, _ = vector_env.reset(reset_seeds)
        states = np.empty((self.max_steps + 1, n, self.state_dim))
        states[0] = observations[:, self.state_indices]
        seen: list[np.ndarray] = [observations] if record else []
        taken: list[np.ndarray] = []
        earned: list[np.ndarray] = []
        total = np.zeros(n)
        steps = np.zeros(n, dtype=np.int64)
        terminated = np.zeros(n, dtype=bool)
        info_success = np.zeros(n, dtype=bool)
        info_key = (
            self.success.get("info_key") if isinstance(self.success, dict) else None
        )
        for t in range(self.max_steps):
            running = ~vector_env.done
            if not running.any():
                break
            actions = self.actions(layers, observations)
            observations, reward, term, _, infos = vector_env.step(actions)
            if record:
                seen.append(observations)
                taken.append(np.asarray(actions, dtype=np.float64).reshape(n, -1))
                earned.append(np.asarray(reward, dtype=np.float64))
            states[t + 1] = observations[:, self.state_indices]
            total += reward
            steps[running] += 1
            terminated |= term
            if info_key is not None:
                for i in np.flatnonzero(running):
                    if info_key in infos[i]:
                        info_success[i] = self._info_success(infos[i][info_key])
        trajectories = [states[: steps[i] + 1, i] for i in range(n)]
        if self.success == "terminated":
            valid = terminated
        elif info_key is not None:
            valid = info_success
        else:
            valid = total >= self.success["reward_at_least"]
        rollouts = Rollouts(
            TrajectoryBatch.from_list(trajectories),
            total,
            valid,
            {"steps": steps, "terminated": terminated},
        )
        if not record:
            return rollouts, None
        return rollouts, _transitions(seen, taken, earned, steps, terminated)

    def _no_rollouts(self) -> Rollouts:
        """The rollouts of no episodes at all."""
        empty = TrajectoryBatch(np.empty((0, self.state_dim)), np.zeros(1, np.int64))
        return Rollouts(
            empty,
            np.zeros(0),
            np.zeros(0, dtype=bool),
            {"steps": np.zeros(0, np.int64), "terminated": np.zeros(0, bool)},
        )

    def _info_success(self, value: Any) -> bool:
        at_least = self.success.get("at_least")
        return bool(value) if at_least is None else float(value) >= at_least

    def modes(self, trajectories: TrajectoryBatch) -> np.ndarray | None:
        """``(n,)`` labels by the ``modes`` rule (None without one)."""
        if self.mode_rule is None:
            return None
        rule = self.mode_rule
        final = np.array([states[-1, rule["state"]] for states in trajectories])
        above = final > rule.get("threshold", 0.0)
        return np.where(above, rule["positive"], rule["negative"])

    def render_frames(self, params: np.ndarray) -> list[np.ndarray]:
        """RGB frames of one ``(param_dim,)`` policy's episode (reset with
        ``reset_seed``, else unseeded)."""
        layers = self.policy.unpack(self.check_params(np.atleast_2d(params)))
        env = self._make_one(render_mode="rgb_array")
        try:
            observation, _ = env.reset(seed=self.reset_seed)
            frames = [np.asarray(env.render())]
            for _ in range(self.max_steps):
                action = self.actions(layers, np.asarray(observation)[None])[0]
                observation, _, term, trunc, _ = env.step(action)
                frames.append(np.asarray(env.render()))
                if term or trunc:
                    break
        finally:
            env.close()
        return frames

    def close(self) -> None:
        """Closes the cached sub-environments."""
        for vector_env in self._vector_envs.values():
            vector_env.close()
        self._vector_envs.clear()


def _transitions(
    seen: list[np.ndarray],
    taken: list[np.ndarray],
    earned: list[np.ndarray],
    steps: np.ndarray,
    terminated: np.ndarray,
) -> Transitions:
    """Every step of ``n`` episodes from the per-step lists: ``seen`` holds T + 1
    ``(n, obs)`` observations, ``taken`` T ``(n, a)`` actions, ``earned`` T ``(n,)``
    rewards; episode i ran ``steps[i]`` of them."""
    per_step = [np.stack(x, axis=1) for x in (seen, taken, earned)]
    observed, acted, rewarded = per_step  # (n, T + 1, obs), (n, T, a), (n, T)
    n = len(steps)
    return Transitions(
        observations=TrajectoryBatch.from_list(
            [observed[i, : steps[i] + 1] for i in range(n)]
        ),
        actions=TrajectoryBatch.from_list([acted[i, : steps[i]] for i in range(n)]),
        rewards=TrajectoryBatch.from_list(
            [rewarded[i, : steps[i], None] for i in range(n)]
        ),
        terminated=terminated,
    )
