"""A batch of state trajectories of possibly different lengths, stored flat.

Every hot path in lfbd (rollouts, encoders) works on whole batches. Trajectories of
different lengths are stored the way sparse matrices store rows: all states of all
trajectories concatenated into one ``(total_states, state_dim)`` array plus an
``offsets`` array, so that per-state work is one vectorised call over the whole batch
and per-trajectory reductions are segment reductions (``np.add.reduceat``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["TrajectoryBatch", "as_trajectory_batch"]


@dataclass(frozen=True)
class TrajectoryBatch:
    """``n`` trajectories, trajectory ``i`` being ``states[offsets[i]:offsets[i+1]]``.

    Attributes:
        states: ``(total_states, state_dim)`` float array, all states concatenated.
        offsets: ``(n + 1,)`` int64 array, ``offsets[0] == 0`` and
            ``offsets[-1] == total_states``, non-decreasing.
    """

    states: np.ndarray
    offsets: np.ndarray

    @classmethod
    def from_array(cls, array: np.ndarray) -> TrajectoryBatch:
        """Builds a batch from an ``(n, T, state_dim)`` array (equal lengths)."""
        array = np.asarray(array, dtype=np.float64)
        if array.ndim != 3:
            raise ValueError(
                f"Expected an (n, T, state_dim) array, got shape {array.shape}."
            )
        n, length, dim = array.shape
        offsets = np.arange(0, (n + 1) * length, length, dtype=np.int64)
        return cls(np.ascontiguousarray(array.reshape(n * length, dim)), offsets)

    @classmethod
    def from_list(cls, trajectories: Sequence[np.ndarray]) -> TrajectoryBatch:
        """Builds a batch from a sequence of ``(T_i, state_dim)`` arrays."""
        arrays = [np.asarray(t, dtype=np.float64) for t in trajectories]
        for i, t in enumerate(arrays):
            if t.ndim != 2:
                raise ValueError(
                    f"Trajectory {i} has shape {t.shape}; expected (T, state_dim)."
                )
        dims = {t.shape[1] for t in arrays}
        if len(dims) > 1:
            raise ValueError(
                f"Trajectories have different state dimensions {sorted(dims)}."
            )
        lengths = np.array([len(t) for t in arrays], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        dim = dims.pop() if dims else 0
        states = np.concatenate(arrays) if arrays else np.empty((0, dim))
        return cls(states, offsets)

    @classmethod
    def concatenate(cls, batches: Sequence[TrajectoryBatch]) -> TrajectoryBatch:
        """One batch holding the trajectories of ``batches``, in order."""
        if not batches:
            raise ValueError("No trajectory batches to concatenate.")
        starts = np.cumsum([0] + [len(b.states) for b in batches[:-1]])
        offsets = np.concatenate(
            [batches[0].offsets[:1]]
            + [b.offsets[1:] + start for b, start in zip(batches, starts, strict=True)]
        ).astype(np.int64)
        return cls(np.concatenate([b.states for b in batches]), offsets)

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def __getitem__(self, index: int) -> np.ndarray:
        """The ``(T_i, state_dim)`` states of trajectory ``index`` (a view)."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"trajectory index {index} out of range for {len(self)}")
        index %= len(self)
        return self.states[self.offsets[index] : self.offsets[index + 1]]

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self[i]

    @property
    def state_dim(self) -> int:
        """Dimension ``d_s`` of one state."""
        return self.states.shape[1]

    @property
    def lengths(self) -> np.ndarray:
        """``(n,)`` number of states of each trajectory."""
        return np.diff(self.offsets)

    @property
    def trajectory_index(self) -> np.ndarray:
        """``(total_states,)`` index of the trajectory each state belongs to."""
        return np.repeat(np.arange(len(self)), self.lengths)

    def to_padded(self, fill: float = np.nan) -> np.ndarray:
        """``(n, T_max, state_dim)`` array; shorter ones padded with ``fill``."""
        lengths = self.lengths
        t_max = int(lengths.max()) if len(lengths) else 0
        out = np.full((len(self), t_max, self.state_dim), fill)
        rows = self.trajectory_index
        cols = np.arange(len(self.states)) - np.repeat(self.offsets[:-1], lengths)
        out[rows, cols] = self.states
        return out


def as_trajectory_batch(
    trajectories: TrajectoryBatch | np.ndarray | Sequence[np.ndarray],
) -> TrajectoryBatch:
    """A :class:`TrajectoryBatch` from itself, ``(n, T, d)`` or a ``(T_i, d)`` list."""
    if isinstance(trajectories, TrajectoryBatch):
        return trajectories
    if isinstance(trajectories, np.ndarray) and trajectories.dtype != object:
        return TrajectoryBatch.from_array(trajectories)
    return TrajectoryBatch.from_list(list(trajectories))
