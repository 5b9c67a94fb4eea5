"""Top-m component codes (Alg. 1) and their likelihood-augmented variant (Table 3)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from sklearn.utils.validation import check_is_fitted

from lfbd.encoders._gmm import SENTINEL, GMMEncoderBase, with_mixture_parameters
from lfbd.measure_space import MeasureSpace
from lfbd.registry._constraints import PositiveInt


def top_m_code(counts: np.ndarray, m: int) -> np.ndarray:
    """Indices of the ``m`` most visited components, most visited first.

    Args:
        counts: ``(n, K)`` number of states assigned to each component.
        m: Code length.

    Returns:
        ``(n, m)`` int64 component indices. Ties are broken by the lower component
        index; positions beyond the number of visited components hold
        `SENTINEL`.
    """
    order = np.argsort(-counts, axis=1, kind="stable")[:, :m]
    visited = np.take_along_axis(counts, order, axis=1) > 0
    code = np.where(visited, order, SENTINEL)
    if code.shape[1] < m:  # fewer components than positions: pad
        pad = np.full((len(code), m - code.shape[1]), SENTINEL, dtype=code.dtype)
        code = np.concatenate([code, pad], axis=1)
    return code


class GMMTopMEncoder(GMMEncoderBase):
    """Code = the ``m`` most frequently assigned mixture components (Alg. 1).

    Each state is assigned its most responsible component (sklearn ``predict``);
    the code lists the ``m`` components with the most states, in descending order of
    count, ties broken by the lower index, padded with ``SENTINEL`` (-1) when fewer
    than ``m`` components are visited. Codes are float arrays of integer values, as
    ribs archives take measures.

    Args:
        m: Code length (6 in the paper).

    The mixture settings (``n_components``, ``n_components_candidates``,
    ``covariance_type``, ``random_state``, ``n_init``, ``standardize``, ...) are
    those of
    [`GMMEncoderBase`][lfbd.encoders.GMMEncoderBase].
    """

    @with_mixture_parameters
    def __init__(
        self,
        *,
        m: PositiveInt = 6,
        **mixture: Any,
    ) -> None:
        super().__init__(**mixture)
        self.m = m

    def fit(self, demos) -> GMMTopMEncoder:
        """Fits the mixture on all demonstration states; returns ``self``."""
        if not isinstance(self.n_components, str) and self.m > int(self.n_components):
            # Checked before the (costly) mixture fit when K is fixed.
            raise ValueError(
                f"m={self.m} exceeds the number of mixture components "
                f"K={self.n_components}; choose m <= K."
            )
        self._fit_mixture(demos)
        if self.m > self.n_components_:
            raise ValueError(
                f"m={self.m} exceeds the number of mixture components "
                f"K={self.n_components_}; choose m <= K."
            )
        return self

    def set_state(
        self, meta: dict[str, Any], arrays: dict[str, np.ndarray]
    ) -> GMMTopMEncoder:
        """The mixture's state, refused when the code length ``m`` exceeds its
        number of components (a file's ``m`` is checked as ``fit`` checks it)."""
        super().set_state(meta, arrays)
        if self.m > self.n_components_:
            raise ValueError(
                f"m={self.m} exceeds the saved mixture's K={self.n_components_} "
                "components."
            )
        return self

    def encode_and_score(self, trajectories) -> tuple[np.ndarray, np.ndarray]:
        """``(n, m)`` codes and ``(n,)`` average log-likelihoods."""
        counts, log_likelihood = self._assign(self._check_batch(trajectories))
        return top_m_code(counts, self.m).astype(np.float64), log_likelihood

    @property
    def measure_space(self) -> MeasureSpace:
        """``m`` integer dimensions in ``[-1, K-1]``; K!/(K-m)! full codes."""
        check_is_fitted(self, "gmm_")
        k = self.n_components_
        return MeasureSpace(
            low=np.full(self.m, float(SENTINEL)),
            high=np.full(self.m, float(k - 1)),
            discrete=True,
            n_codes=math.perm(k, self.m),
        )

    def distance(self, z_a: np.ndarray, z_b: np.ndarray) -> np.ndarray:
        """Mean Bhattacharyya distance between the position-matched components."""
        return self.ranked_distance(
            np.asarray(z_a)[..., : self.m], np.asarray(z_b)[..., : self.m]
        )


class GMMTopMLikelihoodEncoder(GMMTopMEncoder):
    """Top-m code plus one dimension for the trajectory's average likelihood.

    The extra dimension is the bin index of the *relative likelihood*
    ``exp(L - L_ref)``, where ``L`` is the trajectory's average per-state
    log-likelihood and ``L_ref`` the highest one among the demonstrations, clipped to
    ``[0, 1]`` and cut into ``likelihood_bins`` equal bins. Bin ``likelihood_bins-1``
    holds trajectories as typical as the demonstrations; bin 0 the
    out-of-distribution ones.

    Args:
        m: Length of the component part of the code.
        likelihood_bins: Number of likelihood bins.

    The mixture settings (``n_components``, ``n_components_candidates``,
    ``covariance_type``, ``random_state``, ``n_init``, ``standardize``, ...) are
    those of
    [`GMMEncoderBase`][lfbd.encoders.GMMEncoderBase].
    """

    @with_mixture_parameters
    def __init__(
        self,
        *,
        m: PositiveInt = 6,
        likelihood_bins: PositiveInt = 10,
        **mixture: Any,
    ) -> None:
        super().__init__(m=m, **mixture)
        self.likelihood_bins = likelihood_bins

    def likelihood_bin(self, log_likelihood: np.ndarray) -> np.ndarray:
        """``(n,)`` bin index in ``[0, likelihood_bins)`` of average log-likelihoods."""
        relative = np.clip(self.relative_likelihood(log_likelihood), 0.0, 1.0)
        bins = np.floor(relative * self.likelihood_bins)
        return np.minimum(bins, self.likelihood_bins - 1)

    def encode_and_score(self, trajectories) -> tuple[np.ndarray, np.ndarray]:
        """``(n, m + 1)`` codes and ``(n,)`` average log-likelihoods."""
        codes, log_likelihood = super().encode_and_score(trajectories)
        bins = self.likelihood_bin(log_likelihood)
        return np.concatenate([codes, bins[:, None]], axis=1), log_likelihood

    @property
    def measure_space(self) -> MeasureSpace:
        """Top-m dimensions plus one in ``[0, likelihood_bins - 1]``."""
        base = super().measure_space
        return MeasureSpace(
            low=np.append(base.low, 0.0),
            high=np.append(base.high, float(self.likelihood_bins - 1)),
            discrete=True,
            n_codes=None
            if base.n_codes is None
            else base.n_codes * int(self.likelihood_bins),
        )
