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
from typing import Literal

import numpy as np

__all__ = [
    "Trajectories",
    "TrajectoryBatch",
    "as_trajectory_batch",
    "check_trajectories",
    "resample",
]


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
        return int(self.states.shape[1])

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


#: What every method taking trajectories accepts: a batch, an ``(n, T, state_dim)``
#: array or a list of ``(T_i, state_dim)`` arrays.
Trajectories = TrajectoryBatch | np.ndarray | Sequence[np.ndarray]


def as_trajectory_batch(trajectories: Trajectories) -> TrajectoryBatch:
    """A [`TrajectoryBatch`][lfbd.trajectories.TrajectoryBatch] from itself, ``(n, T,
    d)`` or a ``(T_i, d)`` list."""
    if isinstance(trajectories, TrajectoryBatch):
        return trajectories
    if isinstance(trajectories, np.ndarray) and trajectories.dtype != object:
        return TrajectoryBatch.from_array(trajectories)
    return TrajectoryBatch.from_list(list(trajectories))


def check_trajectories(
    trajectories: Trajectories,
    state_dim: int | None = None,
    *,
    what: str = "trajectories",
) -> TrajectoryBatch:
    """Validates trajectories handed to a plugin and returns them as one batch: what
    an encoder's ``fit`` and ``encode_and_score`` (or any plugin taking states) call
    first, as scikit-learn estimators call ``check_array``.

    Args:
        trajectories: A [`TrajectoryBatch`][lfbd.trajectories.TrajectoryBatch], an
            ``(n, T, state_dim)`` array or a list of ``(T_i, state_dim)`` arrays.
        state_dim: The state dimension they must have (e.g. the one the encoder was
            fitted on); None accepts any.
        what: What they are, for messages (``"demonstrations"``).

    Returns:
        The trajectories as a `TrajectoryBatch` (the same object when given one).

    Raises:
        ValueError: Wrong shape or state dimension, a trajectory without states, or
            a NaN or infinite state; one sentence naming ``what`` and the value.
    """
    try:
        batch = as_trajectory_batch(trajectories)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what}: {error}") from None
    if state_dim is not None and len(batch) and batch.state_dim != state_dim:
        raise ValueError(
            f"{what} have state dimension {batch.state_dim}, but states of "
            f"dimension {state_dim} are expected (the dimension the encoder was "
            "fitted on)."
        )
    if np.any(batch.lengths < 1):
        empty = int(np.flatnonzero(batch.lengths < 1)[0])
        raise ValueError(f"{what}: trajectory {empty} has no states.")
    if not np.all(np.isfinite(batch.states)):
        row = int(np.flatnonzero(~np.isfinite(batch.states).all(axis=1))[0])
        owner = int(np.searchsorted(batch.offsets, row, side="right") - 1)
        raise ValueError(f"{what}: trajectory {owner} holds a NaN or infinite state.")
    return batch


def resample(
    trajectories: Trajectories,
    length: int = 50,
    *,
    by: Literal["time", "arc_length"] = "time",
) -> np.ndarray:
    """``(n, length, d)``: every trajectory linearly resampled to ``length`` states.

    ``by="time"`` spaces the new states evenly in time (state ``k`` of ``length``
    of one trajectory against state ``k`` of another, whatever their lengths);
    ``by="arc_length"`` spaces them evenly along the path, so that how fast a
    trajectory moves does not matter (a trajectory that does not move repeats its
    first state). The first and last states are kept. No Python loop over the
    trajectories: one gather for the whole batch.

    Raises:
        ValueError: ``length`` < 2, an empty trajectory, or an unknown ``by``.
    """
    if length < 2:
        raise ValueError(f"length must be at least 2, got {length}.")
    if by not in ("time", "arc_length"):
        raise ValueError(f"by must be 'time' or 'arc_length', got {by!r}.")
    batch = as_trajectory_batch(trajectories)
    lengths = batch.lengths
    if np.any(lengths < 1):
        raise ValueError(f"trajectory {int(np.argmin(lengths))} has no states.")
    n = len(batch)
    start = batch.offsets[:-1, None]
    grid = np.linspace(0.0, 1.0, length)[None, :]  # (1, L)
    if by == "time":
        u = grid * (lengths[:, None] - 1)  # (n, L) fractional state positions
        low = np.floor(u).astype(np.int64)
    else:
        # Cumulative arc length of each state within its trajectory, normalised to
        # [0, 1]; the sample at fraction q of trajectory i lies in the segment that
        # one searchsorted over the keys i + s (increasing across the batch) finds.
        step = np.linalg.norm(np.diff(batch.states, axis=0), axis=1)
        step = np.concatenate([[0.0], step])
        step[batch.offsets[:-1][lengths > 0]] = 0.0  # no step into a trajectory
        owner = batch.trajectory_index
        cumulative = np.cumsum(step)
        cumulative -= np.repeat(cumulative[batch.offsets[:-1]], lengths)
        total = np.repeat(cumulative[batch.offsets[1:] - 1], lengths)
        fraction = np.divide(
            cumulative, total, out=np.zeros_like(cumulative), where=total > 0
        )
        keys = owner + fraction * (1 - 1e-12)
        targets = np.arange(n)[:, None] + grid * (1 - 1e-12)
        position = np.searchsorted(keys, targets.ravel(), side="right") - 1
        position = position.reshape(n, length)
        low = np.clip(position - start, 0, lengths[:, None] - 1)
        high_index = np.minimum(low + 1, lengths[:, None] - 1)
        a = fraction[start + low]
        b = fraction[start + high_index]
        span = b - a
        within = np.divide(grid - a, span, out=np.zeros_like(span), where=span > 0)
        u = low + np.clip(within, 0.0, 1.0)
    low = np.minimum(low, lengths[:, None] - 1)
    high = np.minimum(low + 1, lengths[:, None] - 1)
    weight = (u - low)[..., None]
    resampled: np.ndarray = (1 - weight) * batch.states[start + low]
    resampled += weight * batch.states[start + high]
    return resampled
