"""What an archive needs to know about an encoder's codes.

A leaf module: encoders produce a [`MeasureSpace`][lfbd.measure_space.MeasureSpace],
archive factories and the archive file format consume it, and neither side imports the
other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MeasureSpace"]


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
        counts: np.ndarray = (np.round(self.high - self.low) + 1).astype(np.int64)
        return counts
