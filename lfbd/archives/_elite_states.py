"""The states of an archive's valid elites, kept from the search's own rollouts.

A run's analysis and plots need the trajectory of every valid elite. The search has
already simulated each of them once; `EliteStates` keeps those states as the elites
enter the archive, so that the post-run steps read them instead of simulating the
elites again (for a simulator of milliseconds per episode, the re-simulation cost as
much as a tenth of the search). An elite is known by its rollout seed, which is
unique per evaluation, so whichever row of a batch won a cell is the one kept, and
an entry is read only while the archive's elite there still has its seed.

The store is a cache of what re-simulation would give (rollouts are deterministic
per rollout seed), never a source of truth: it is not saved in checkpoints, and a
resumed run, whose elites from before the checkpoint it does not hold, re-simulates.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lfbd.trajectories import TrajectoryBatch


class EliteStates:
    """``archive index -> (rollout seed, (T_i, state_dim) states)`` of the archive's
    valid elites.

    The run loop records the valid rows that became elites. An entry whose cell was
    later taken by a not-valid elite is left in place: `batch()` is asked for valid
    elites only, and checks each entry's rollout seed against the archive's.
    """

    def __init__(self) -> None:
        self._by_index: dict[int, tuple[int, np.ndarray]] = {}
        self.complete = True  # False once an elite may be missing (a resumed run)

    def __len__(self) -> int:
        return len(self._by_index)

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (a checkpoint) without the states: a resumed run re-simulates."""
        return {"_by_index": {}, "complete": False}

    def record(
        self,
        rows: np.ndarray,
        indices: np.ndarray,
        rollout_seeds: np.ndarray,
        states: TrajectoryBatch,
    ) -> None:
        """Keeps the states of the valid rows of a batch that just became elites.

        Args:
            rows: ``(k,)`` those rows' positions in the batch.
            indices: ``(k,)`` their cells' archive indices.
            rollout_seeds: ``(k,)`` their rollout seeds (unique per evaluation).
            states: The whole batch's trajectories.
        """
        offsets = states.offsets
        for row, index, seed in zip(rows, indices, rollout_seeds, strict=True):
            trajectory = states.states[offsets[row] : offsets[row + 1]].copy()
            self._by_index[int(index)] = (int(seed), trajectory)

    def batch(
        self, indices: np.ndarray, rollout_seeds: np.ndarray
    ) -> TrajectoryBatch | None:
        """The states of the valid elites at ``(n,)`` archive ``indices`` (whose
        rollout seeds are ``(n,)`` ``rollout_seeds``), in that order, or None when
        one of them is not held."""
        if not self.complete or not len(indices):
            return None
        trajectories = []
        for index, seed in zip(indices, rollout_seeds, strict=True):
            held = self._by_index.get(int(index))
            if held is None or held[0] != int(seed):
                return None
            trajectories.append(held[1])
        return TrajectoryBatch.from_list(trajectories)
