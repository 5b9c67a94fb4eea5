"""The states of an archive's valid elites, kept from the search's own rollouts.

A run's analysis and plots need the trajectory of every valid elite. The search has
already simulated each of them once; `EliteStates` keeps those states as the elites
enter the archive, so that the post-run steps read them instead of simulating the
elites again (for a simulator of milliseconds per episode, the re-simulation cost as
much as a tenth of the search). An elite is known by its rollout seed, which is
unique per evaluation, so whichever row of a batch won a cell is the one kept.

The store is a cache of what re-simulation would give (rollouts are deterministic
per rollout seed), never a source of truth: it is not saved in checkpoints, and a
resumed run, whose elites from before the checkpoint it does not hold, re-simulates.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from ribs.archives import ArchiveBase

from lfbd.trajectories import TrajectoryBatch


class EliteStates:
    """``archive index -> (T_i, state_dim) states`` of the archive's valid elites."""

    def __init__(self) -> None:
        self._by_index: dict[int, np.ndarray] = {}
        self.complete = True  # False once an elite may be missing (a resumed run)

    def __len__(self) -> int:
        return len(self._by_index)

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (a checkpoint) without the states: a resumed run re-simulates."""
        return {"_by_index": {}, "complete": False}

    def record(
        self,
        archive: ArchiveBase,
        measures: np.ndarray,
        rollout_seeds: np.ndarray,
        valid: np.ndarray,
        states: TrajectoryBatch,
    ) -> None:
        """Notes which rows of a batch just added to ``archive`` became elites.

        Args:
            archive: The archive the batch was added to (by ``add`` or a
                scheduler's ``tell``); its elites carry ``rollout_seed``.
            measures: ``(n, code_dim)`` codes of the batch.
            rollout_seeds: ``(n,)`` rollout seeds of the batch (unique per row).
            valid: ``(n,)`` whether each row is valid.
            states: The batch's ``n`` trajectories.
        """
        occupied, data = archive.retrieve(measures)
        won = np.asarray(occupied, dtype=bool) & (
            np.asarray(data["rollout_seed"]) == np.asarray(rollout_seeds)
        )
        rows = np.flatnonzero(won)
        if not len(rows):
            return
        indices = np.asarray(data["index"])[rows]
        keep = np.asarray(valid, dtype=bool)[rows]
        offsets = states.offsets
        for row, index, is_valid in zip(rows, indices, keep, strict=True):
            if is_valid:
                self._by_index[int(index)] = states.states[
                    offsets[row] : offsets[row + 1]
                ].copy()
            else:  # a not-valid elite took the cell of a valid one, if any
                self._by_index.pop(int(index), None)

    def batch(self, indices: np.ndarray) -> TrajectoryBatch | None:
        """The states of the elites at ``(n,)`` archive ``indices``, in that order,
        or None when one of them is not held."""
        if not self.complete or not len(indices):
            return None
        try:
            return TrajectoryBatch.from_list([self._by_index[int(i)] for i in indices])
        except KeyError:
            return None
