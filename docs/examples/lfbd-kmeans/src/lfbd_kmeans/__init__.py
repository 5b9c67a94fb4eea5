"""Top-m k-means codes: an example third-party encoder for lfbd."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from sklearn.cluster import KMeans
from sklearn.utils.validation import check_is_fitted

from lfbd.encoders import SENTINEL, Encoder, MeasureSpace, top_m_code
from lfbd.registry import PositiveInt
from lfbd.trajectories import check_trajectories

__all__ = ["KMeansTopMEncoder"]


class KMeansTopMEncoder(Encoder):
    """Code = the ``m`` k-means clusters most of a trajectory's states fall into.

    Args:
        n_clusters: Number of k-means clusters K.
        m: Code length.
        n_init: k-means restarts (scikit-learn's ``n_init``).
        random_state: Seed of the k-means initialisation.
    """

    # What encode_and_score's score is, for the colour bars of lfbd's plots.
    score_label: ClassVar[str] = "minus mean squared distance to the centres"

    def __init__(
        self,
        *,
        n_clusters: PositiveInt = 20,
        m: PositiveInt = 6,
        n_init: PositiveInt = 4,
        random_state: int = 0,
    ) -> None:
        self.n_clusters = n_clusters
        self.m = m
        self.n_init = n_init
        self.random_state = random_state

    def fit(self, demos) -> KMeansTopMEncoder:
        """Clusters every demonstration state; returns ``self``."""
        # Each parameter's own range is declared above (checked by lfbd in a
        # config and when the encoder is built); fit checks how they relate.
        if self.m > self.n_clusters:
            raise ValueError(
                f"m={self.m} exceeds n_clusters={self.n_clusters}; choose "
                "m <= n_clusters."
            )
        batch = check_trajectories(demos, what="demonstrations")
        # A fitted scikit-learn estimator as an attribute: Encoder's default
        # get_state / set_state save it without pickle (no persistence code here).
        self.kmeans_ = KMeans(
            n_clusters=self.n_clusters,
            n_init=self.n_init,
            random_state=self.random_state,
        ).fit(batch.states)
        self.state_dim_ = batch.state_dim
        return self

    def encode_and_score(self, trajectories) -> tuple[np.ndarray, np.ndarray]:
        """``(n, m)`` codes and ``(n,)`` minus mean squared distances to the centres."""
        check_is_fitted(self, "kmeans_")
        batch = check_trajectories(trajectories, self.state_dim_, what="trajectories")
        distances = self.kmeans_.transform(batch.states)  # (total_states, K)
        nearest = distances.argmin(axis=1)
        owner = batch.trajectory_index
        counts = np.zeros((len(batch), self.n_clusters), dtype=np.int64)
        np.add.at(counts, (owner, nearest), 1)
        squared = distances.min(axis=1) ** 2
        closeness = -np.bincount(owner, squared, minlength=len(batch))
        score = closeness / np.maximum(batch.lengths, 1)
        return top_m_code(counts, self.m).astype(np.float64), score

    @property
    def measure_space(self) -> MeasureSpace:
        """``m`` integer dimensions in ``[-1, K-1]``; K!/(K-m)! full codes."""
        check_is_fitted(self, "kmeans_")
        return MeasureSpace(
            low=np.full(self.m, float(SENTINEL)),
            high=np.full(self.m, float(self.n_clusters - 1)),
            discrete=True,
            n_codes=math.perm(self.n_clusters, self.m),
        )

    def distance(self, z_a: np.ndarray, z_b: np.ndarray) -> np.ndarray:
        """Share of code positions that differ (0 for equal codes, 1 at most)."""
        return np.mean(np.asarray(z_a) != np.asarray(z_b), axis=-1)
