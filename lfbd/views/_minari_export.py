"""``lfbd export --format minari``: the archive as a Minari dataset (Farama's
offline-RL format; ``pip install 'lfbd[minari]'``).

One episode per elite, re-simulated with its rollout seed, under
``RUN/export/minari`` with the id ``lfbd/<run name>/archive-v0``:

- In an environment that records steps (``Environment.transitions``: planning,
  gymnasium, highway, Franka), the episode holds the real observations, actions
  and rewards (they sum to the elite's reward), with ``terminations`` at the end
  of an episode that ended in a terminal state and ``truncations`` at the end of
  the others.
- Elsewhere it is state-only: the observations are the states, the actions have
  dimension 0, the elite's reward is at its last step, and a valid episode
  terminates, an invalid one is truncated.

Every episode's metadata (``dataset.storage.get_episode_metadata``) holds the
elite's ``archive_index``, ``code``, ``log_likelihood``, ``valid``, ``reward``,
``solution`` and, where the environment labels modes, its ``mode``. Load the
dataset with ``MINARI_DATASETS_PATH=RUN/export/minari`` and
``minari.load_dataset("lfbd/<run name>/archive-v0")``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from lfbd.envs import Transitions
from lfbd.errors import MissingExtraError
from lfbd.utils._atomic import refuse_links
from lfbd.views._run_like import RunLike, resimulate


def minari_id(run: RunLike) -> str:
    """The Minari dataset id of a run's archive: ``lfbd/<run name>/archive-v0``."""
    return f"lfbd/{run.config.name}/archive-v0"


@contextmanager
def _datasets_path(folder: Path) -> Iterator[None]:
    """Minari reads its datasets folder from ``MINARI_DATASETS_PATH`` only."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(folder.resolve())
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def _state_only(states: Any, reward: np.ndarray, valid: np.ndarray) -> Transitions:
    """Episodes of states with no actions: the reward at the last step."""
    from lfbd.trajectories import TrajectoryBatch

    steps = np.maximum(states.lengths - 1, 0)
    rewards = [np.zeros((s, 1)) for s in steps]
    for i, s in enumerate(steps):
        if s:
            rewards[i][-1, 0] = reward[i]
    return Transitions(
        observations=states,
        actions=TrajectoryBatch.from_list([np.zeros((s, 0)) for s in steps]),
        rewards=TrajectoryBatch.from_list(rewards),
        terminated=np.asarray(valid, dtype=bool) & (steps > 0),
    )


def _box(dim: int) -> Any:
    import gymnasium

    return gymnasium.spaces.Box(-np.inf, np.inf, (dim,), dtype=np.float64)


def write_minari(run: RunLike, folder: str | Path, *, valid_only: bool = False) -> str:
    """Writes the archive of ``run`` as a Minari dataset under ``folder`` (the
    module docstring says what it holds); returns its id.

    Raises:
        MissingExtraError: minari is not installed (``pip install 'lfbd[minari]'``).
        ValueError: ``folder`` already holds a dataset of that id.
        lfbd.utils._atomic.SymlinkedFolderError: Inside the run folder, a folder on
            the way to the dataset is a symbolic link.
    """
    try:
        import minari
        from minari.data_collector.episode_buffer import EpisodeBuffer
    except ImportError:
        raise MissingExtraError("Exporting to Minari", "minari", "minari") from None
    folder = Path(folder)
    dataset_id = minari_id(run)
    if run.path is not None:  # Minari writes through links: none on the way
        refuse_links(folder / dataset_id, run.path)
    if (folder / dataset_id).exists():
        raise ValueError(
            f"{str(folder / dataset_id)!r} already holds a Minari dataset; remove it "
            "or export elsewhere with --out."
        )
    data = run.archive.data()
    keep = data["valid"].astype(bool) if valid_only else np.ones(len(run.archive), bool)
    solutions = data["solution"][keep]
    seeds = data.get("rollout_seed")
    seeds = None if seeds is None else np.asarray(seeds[keep], dtype=np.uint64)
    env = run.environment
    recorded = env.transitions(solutions, seeds)
    states = resimulate(env, solutions, seeds).states
    steps = recorded
    if steps is None:
        steps = _state_only(states, data["objective"][keep], data["valid"][keep])
    modes = env.modes(states) if len(states) else None
    buffers = []
    for i in range(len(solutions)):
        actions = steps.actions[i]
        end = np.zeros(len(actions), dtype=bool)
        end[-1:] = True
        buffers.append(
            EpisodeBuffer(
                id=i,
                observations=steps.observations[i],
                actions=actions,
                rewards=steps.rewards[i][:, 0],
                terminations=end & bool(steps.terminated[i]),
                truncations=end & (not steps.terminated[i]),
            )
        )
    kind = "per-step observations, actions, rewards" if recorded else "state-only"
    with _datasets_path(folder), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "no env spec": none to give
        dataset = minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            observation_space=_box(steps.observations.state_dim),
            action_space=_box(steps.actions.state_dim),
            algorithm_name="LfBD (MAP-Elites over GMM codes)",
            description=(
                f"The archive of lfbd run {run.config.name!r}: one episode per "
                f"{'valid ' if valid_only else ''}elite, {kind}."
            ),
            data_format="hdf5",
        )
        dataset.storage.update_episode_metadata(
            [
                {
                    "archive_index": int(data["index"][keep][i]),
                    "code": data["measures"][keep][i],
                    "log_likelihood": float(data["log_likelihood"][keep][i]),
                    "valid": bool(data["valid"][keep][i]),
                    "reward": float(data["objective"][keep][i]),
                    "solution": solutions[i],
                    **({} if modes is None else {"mode": str(modes[i])}),
                }
                for i in range(len(solutions))
            ]
        )
    return dataset_id
