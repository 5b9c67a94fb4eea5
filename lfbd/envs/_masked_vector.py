"""Sub-environments of one batch of episodes, stepped in one process."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


class MaskedSyncVectorEnv:
    """``n`` sub-environments stepped in one process, finished ones masked out.

    Gymnasium's own ``SyncVectorEnv`` either resets a sub-environment whose
    episode has ended (autoreset ``NextStep``/``SameStep``) or refuses to step it
    (``Disabled``); here such a sub-environment is simply held: `step()` leaves
    it untouched and reports its final observation again with zero reward. An
    episode rollout needs exactly that: every sub-environment runs one episode from
    its own seed.

    Args:
        make_env: Builds one sub-environment.
        num_envs: Number of sub-environments ``n``.
    """

    def __init__(self, make_env: Callable[[], Any], num_envs: int) -> None:
        self.envs = [make_env() for _ in range(num_envs)]
        self.num_envs = num_envs
        self.single_action_space = self.envs[0].action_space
        self._observations: np.ndarray | None = None
        self.done = np.zeros(num_envs, dtype=bool)

    def reset(self, seeds: Sequence[int | None]) -> tuple[np.ndarray, list[dict]]:
        """Resets sub-environment ``i`` with ``seeds[i]``; returns ``(n, obs_dim)``
        observations and the ``n`` reset infos."""
        if len(seeds) != self.num_envs:
            raise ValueError(f"{len(seeds)} seeds for {self.num_envs} environments.")
        results = [env.reset(seed=s) for env, s in zip(self.envs, seeds, strict=True)]
        self._observations = np.stack([np.asarray(obs) for obs, _ in results])
        self.done[:] = False
        return self._observations.copy(), [info for _, info in results]

    def step(
        self, actions: np.ndarray | Sequence[Any]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Steps every sub-environment whose episode runs with its action.

        Returns:
            ``(n, obs_dim)`` observations, ``(n,)`` rewards (0 where held), ``(n,)``
            terminated and ``(n,)`` truncated flags of this step, and ``n`` infos
            (empty where held).
        """
        if self._observations is None:
            raise RuntimeError("MaskedSyncVectorEnv.step before reset.")
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(~self.done):
            obs, reward, term, trunc, info = self.envs[i].step(actions[int(i)])
            self._observations[i] = obs
            rewards[i], terminated[i], truncated[i], infos[i] = (
                reward,
                term,
                trunc,
                info,
            )
        self.done |= terminated | truncated
        return self._observations.copy(), rewards, terminated, truncated, infos

    def close(self) -> None:
        for env in self.envs:
            env.close()
