"""The encoder interface and the description of the code (measure) space."""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator

from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch

__all__ = ["Encoder", "MeasureSpace"]


@dataclass(frozen=True)
class MeasureSpace:
    """What an archive factory needs to know about an encoder's codes.

    Attributes:
        low: ``(d_z,)`` smallest value of each code dimension.
        high: ``(d_z,)`` largest value of each code dimension.
        discrete: Whether every code dimension takes integer values only.
        n_codes: Number of codes the encoder can produce (used for archive
            coverage), or None when the space is continuous.
    """

    low: np.ndarray
    high: np.ndarray
    discrete: bool
    n_codes: int | None = None

    @property
    def dim(self) -> int:
        """Code dimension ``d_z``."""
        return len(self.low)

    @property
    def ranges(self) -> list[tuple[float, float]]:
        """``[(low, high), ...]`` per dimension, as ribs archives take them."""
        return [(float(a), float(b)) for a, b in zip(self.low, self.high, strict=True)]

    @property
    def values_per_dim(self) -> np.ndarray:
        """``(d_z,)`` number of integer values of each dimension (discrete spaces)."""
        if not self.discrete:
            raise ValueError("A continuous measure space has no finite value count.")
        return (np.round(self.high - self.low) + 1).astype(np.int64)


class Encoder(BaseEstimator, abc.ABC):
    """Projects state trajectories onto codes (behaviour descriptors).

    scikit-learn conventions: hyper-parameters are ``__init__`` arguments, ``fit``
    learns attributes with a trailing underscore and returns ``self``, and every
    other method raises :class:`sklearn.exceptions.NotFittedError` before ``fit``.

    Trajectory arguments accept a :class:`~lfbd.trajectories.TrajectoryBatch`, an
    ``(n, T, state_dim)`` array or a list of ``(T_i, state_dim)`` arrays.
    """

    @abc.abstractmethod
    def fit(self, demos) -> Encoder:
        """Fits the encoder to demonstrations; returns ``self``."""

    @abc.abstractmethod
    def encode_and_score(self, trajectories) -> tuple[np.ndarray, np.ndarray]:
        """Codes and average log-likelihoods in one pass.

        Returns:
            ``(codes, log_likelihood)`` of shapes ``(n, d_z)`` and ``(n,)``.
        """

    def encode(self, trajectories) -> np.ndarray:
        """``(n, d_z)`` codes of ``n`` trajectories."""
        return self.encode_and_score(trajectories)[0]

    def log_likelihood(self, trajectories) -> np.ndarray:
        """``(n,)`` average per-state log-likelihood of each trajectory."""
        return self.encode_and_score(trajectories)[1]

    @property
    @abc.abstractmethod
    def measure_space(self) -> MeasureSpace:
        """Bounds and discreteness of the codes (available after ``fit``)."""

    @abc.abstractmethod
    def distance(self, z_a: np.ndarray, z_b: np.ndarray) -> np.ndarray:
        """Distance between codes, broadcast over leading dimensions.

        Args:
            z_a: ``(..., d_z)`` codes.
            z_b: ``(..., d_z)`` codes, broadcastable against ``z_a``.

        Returns:
            ``(...)`` non-negative distances, 0 for equal codes.
        """

    @staticmethod
    def _as_batch(trajectories, state_dim: int, what: str) -> TrajectoryBatch:
        batch = as_trajectory_batch(trajectories)
        if len(batch) and batch.state_dim != state_dim:
            raise ValueError(
                f"{what} have state dimension {batch.state_dim}, but the encoder was "
                f"fitted on states of dimension {state_dim}."
            )
        if np.any(batch.lengths < 1):
            empty = int(np.flatnonzero(batch.lengths < 1)[0])
            raise ValueError(f"{what}: trajectory {empty} has no states.")
        if not np.all(np.isfinite(batch.states)):
            raise ValueError(f"{what} contain NaN or inf states.")
        return batch
