"""The K-dimensional visitation-frequency code (the alternative of Sec. 4.1)."""

from __future__ import annotations

import numpy as np
from sklearn.utils.validation import check_is_fitted

from lfbd.encoders._gmm import SENTINEL, GMMEncoderBase
from lfbd.measure_space import MeasureSpace


class GMMFrequencyEncoder(GMMEncoderBase):
    """Code = fraction of the trajectory's states assigned to each of the K components.

    The code is continuous (each entry in ``[0, 1]``, summing to 1), so it suits the
    ``grid`` and ``cvt`` archives rather than ``hashed``.

    Args: see [`GMMEncoderBase`][lfbd.encoders.GMMEncoderBase].
    """

    def fit(self, demos) -> GMMFrequencyEncoder:
        """Fits the mixture on all demonstration states; returns ``self``."""
        self._fit_mixture(demos)
        return self

    def encode_and_score(self, trajectories) -> tuple[np.ndarray, np.ndarray]:
        """``(n, K)`` visitation frequencies and ``(n,)`` average log-likelihoods."""
        batch = self._check_batch(trajectories)
        counts, log_likelihood = self._assign(batch)
        return counts / batch.lengths[:, None], log_likelihood

    @property
    def measure_space(self) -> MeasureSpace:
        """K continuous dimensions in ``[0, 1]``."""
        check_is_fitted(self, "gmm_")
        k = self.n_components_
        return MeasureSpace(low=np.zeros(k), high=np.ones(k), discrete=False)

    def distance(self, z_a: np.ndarray, z_b: np.ndarray) -> np.ndarray:
        """Bhattacharyya distance between components matched by frequency rank.

        Both frequency vectors are turned into the ranking of all visited components
        (most frequent first, ties to the lower index) and compared position by
        position, as the top-m encoders do with ``m = K``.
        """
        a, b = np.broadcast_arrays(np.asarray(z_a), np.asarray(z_b))
        return self.ranked_distance(_ranking(a), _ranking(b))


def _ranking(frequencies: np.ndarray) -> np.ndarray:
    order = np.argsort(-frequencies, axis=-1, kind="stable")
    visited = np.take_along_axis(frequencies, order, axis=-1) > 0
    return np.where(visited, order, SENTINEL)
