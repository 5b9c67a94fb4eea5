"""The environment interface: batch-first rollouts of parameterised policies."""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfbd.errors import LfbdError
from lfbd.trajectories import TrajectoryBatch


class NoDemonstrationsError(LfbdError, ValueError):
    """The environment ships no demonstrations; the config must give its own with
    ``demos: {path: ...}``."""


@dataclass(frozen=True)
class Rollouts:
    """The outcome of evaluating a batch of ``n`` policy parameter vectors.

    Attributes:
        states: The ``n`` state trajectories, trajectory ``i`` of shape
            ``(T_i, state_dim)``.
        reward: ``(n,)`` task reward of each rollout (higher is better).
        valid: ``(n,)`` bool, whether each rollout solves the task.
        info: Extra per-rollout arrays, each with ``n`` as first dimension.
    """

    states: TrajectoryBatch
    reward: np.ndarray
    valid: np.ndarray
    info: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.states)
        for name, arr in (("reward", self.reward), ("valid", self.valid)):
            if np.shape(arr) != (n,):
                raise ValueError(
                    f"Rollouts.{name} has shape {np.shape(arr)}; expected ({n},)."
                )
        if not np.all(np.isfinite(self.reward)):
            raise ValueError("Rollouts.reward contains NaN or inf.")

    def __len__(self) -> int:
        return len(self.states)

    @classmethod
    def concatenate(cls, parts: Sequence[Rollouts]) -> Rollouts:
        """One batch of the rollouts of ``parts``, in order."""
        if not parts:
            raise ValueError("No rollouts to concatenate.")
        info_keys = set(parts[0].info)
        for part in parts[1:]:
            if set(part.info) != info_keys:
                raise ValueError("Rollouts to concatenate carry different info keys.")
        return cls(
            states=TrajectoryBatch.concatenate([p.states for p in parts]),
            reward=np.concatenate([p.reward for p in parts]),
            valid=np.concatenate([p.valid for p in parts]),
            info={k: np.concatenate([p.info[k] for p in parts]) for k in info_keys},
        )


@dataclass(frozen=True)
class Transitions:
    """Per-step records of ``n`` episodes, for offline RL and behaviour cloning.

    Episode ``i`` has ``T_i`` steps: ``T_i + 1`` observations (the first before any
    action), ``T_i`` actions and rewards.

    Attributes:
        observations: Episode ``i``: ``(T_i + 1, obs_dim)``.
        actions: Episode ``i``: ``(T_i, action_dim)``.
        rewards: Episode ``i``: ``(T_i, 1)``; they sum to the episode's reward.
        terminated: ``(n,)`` bool: the episode ended in a terminal state (its last
            step is a termination; otherwise a truncation).
    """

    observations: TrajectoryBatch
    actions: TrajectoryBatch
    rewards: TrajectoryBatch
    terminated: np.ndarray

    def __post_init__(self) -> None:
        steps = self.actions.lengths
        if not (
            np.array_equal(self.observations.lengths, steps + 1)
            and np.array_equal(self.rewards.lengths, steps)
            and np.shape(self.terminated) == (len(steps),)
        ):
            raise ValueError(
                "Transitions: each episode needs one more observation than actions, "
                "one reward per action and one terminated flag."
            )


class Environment(abc.ABC):
    """A simulator that rolls out a batch of parameterised policies at once.

    Subclasses set `param_dim`, `param_bounds`, `state_dim` and
    implement [`evaluate()`][lfbd.envs.Environment.evaluate], and
    [`demos()`][lfbd.envs.Environment.demos] where the environment comes with
    demonstrations of its own. Environments are built from a spec (registry name +
    keyword arguments, see [`lfbd.envs.make()`][lfbd.envs.make]), never pickled live, so
    that a worker process can rebuild its own copy.
    """

    #: Dimension of the policy parameter vector θ.
    param_dim: int
    #: ``(param_dim, 2)`` array of (low, high) bounds of each parameter.
    param_bounds: np.ndarray
    #: Dimension ``d_s`` of one observed state.
    state_dim: int
    #: A lower bound on the reward, subtracted from rewards for the QD score.
    qd_score_offset: float = 0.0
    #: Axis labels, with units, of the state coordinates the figures draw (the first
    #: two); coordinates past its end are labelled ``state i`` (`state_label()`).
    state_labels: tuple[str, ...] = ()

    def state_label(self, coordinate: int) -> str:
        """The axis label of state coordinate ``coordinate`` (`state_labels`, else
        ``"state {coordinate}"``)."""
        if coordinate < len(self.state_labels):
            return self.state_labels[coordinate]
        return f"state {coordinate}"

    @abc.abstractmethod
    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        """Rolls out a batch of policies.

        Args:
            params: ``(n, param_dim)`` policy parameters.
            seeds: ``(n,)`` uint64 seed of each rollout, derived by the run from the
                run seed and the rollout's position in the run. A stochastic
                environment draws rollout ``i``'s randomness from
                ``np.random.default_rng(seeds[i])`` only, so that results do not depend
                on how a batch is split among workers. Deterministic environments
                ignore it; None means "unseeded".

        Returns:
            [`Rollouts`][lfbd.envs.Rollouts] with ``n`` trajectories, rewards and
            validity flags.
        """

    def demos(self) -> TrajectoryBatch:
        """The experiment's state-only demonstrations.

        Trajectory ``i`` has shape ``(T_i, state_dim)``. Used when the config gives
        no ``demos: {path: ...}``.

        Raises:
            NoDemonstrationsError: The default: the environment ships none.
        """
        raise NoDemonstrationsError(
            f"Environment {type(self).__name__} ships no demonstrations; give your "
            "own in the config with demos: {path: FILE}."
        )

    def transitions(
        self, params: np.ndarray, seeds: np.ndarray | None = None
    ) -> Transitions | None:
        """Optional: the per-step observations, actions and rewards of the rollouts
        of ``params`` (as [`evaluate()`][lfbd.envs.Environment.evaluate] with the same
        seeds would run them).

        Never called by the search, which stays state-only; ``lfbd export --format
        minari`` re-simulates the chosen elites with it. The default records none
        (None).
        """
        return None

    def plot_background(self, ax: Any) -> None:  # noqa: B027 - optional hook
        """Draws the static scene (obstacles, road) on a matplotlib ``Axes``.

        The default draws nothing.
        """

    def modes(self, trajectories: TrajectoryBatch) -> np.ndarray | None:
        """``(n,)`` string label of the way each trajectory solves the task, or None.

        Optional: environments whose solutions fall into known modes (which side of
        an obstacle a path passes) label them, so that the analysis can count
        elites per mode. The default has no labeller.
        """
        return None

    def validate_states(self, trajectories: TrajectoryBatch) -> np.ndarray | None:
        """``(n,)`` bool: whether each state trajectory, taken as it is, solves the
        task, or None.

        Optional: for environments whose validity is a property of the states alone
        (a collision-free path from start to goal), so that trajectories produced
        without a policy (a generative model's samples, a regression's prediction)
        can be checked. The default cannot tell.
        """
        return None

    def control_points(self, params: np.ndarray) -> np.ndarray | None:
        """``(n, k, 2)`` points each of ``n`` policies is built from, in the first two
        state coordinates (a spline's free control points), or None.

        Optional: the trajectory plot draws them, sized by likelihood (the paper's
        Fig. 6 C). The default has none.
        """
        return None

    def render_frames(self, params: np.ndarray) -> list[np.ndarray]:
        """RGB frames ``(H, W, 3)`` uint8 of one ``(param_dim,)`` policy's rollout.

        Optional; the default says the environment cannot render.
        """
        raise NotImplementedError(
            f"Environment {type(self).__name__} cannot render frames."
        )

    def check_params(self, params: np.ndarray) -> np.ndarray:
        """Validates a parameter batch; returns an ``(n, param_dim)`` float array."""
        params = np.asarray(params, dtype=np.float64)
        if params.ndim != 2 or params.shape[1] != self.param_dim:
            raise ValueError(
                f"params has shape {params.shape}; expected (n, {self.param_dim})."
            )
        if not np.all(np.isfinite(params)):
            raise ValueError("params contains NaN or inf.")
        return params
