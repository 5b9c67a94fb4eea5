"""The encoder interface."""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator

from lfbd.measure_space import MeasureSpace
from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch

__all__ = ["Encoder"]


class Encoder(BaseEstimator, abc.ABC):
    """Projects state trajectories onto codes (behaviour descriptors).

    scikit-learn conventions: hyper-parameters are ``__init__`` arguments, ``fit``
    learns attributes with a trailing underscore and returns ``self``, and every
    other method raises `sklearn.exceptions.NotFittedError` before ``fit``.

    Trajectory arguments accept a
    [`TrajectoryBatch`][lfbd.trajectories.TrajectoryBatch], an ``(n, T, state_dim)``
    array or a list of ``(T_i, state_dim)`` arrays.

    Attributes:
        score_label: What the score of
            [`encode_and_score()`][lfbd.encoders.Encoder.encode_and_score] measures,
            as plots and reports name it (the mixture encoders': the average
            log-likelihood; a plugin whose score is something else says so here).
    """

    score_label: ClassVar[str] = "average log-likelihood"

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

    def state_regions(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The regions of the state space whose visits the codes count, for plots
        and summaries: ``(K, d)`` centres and ``(K, d, d)`` covariances in state
        units, or None for an encoder without such regions (the default). The
        mixture encoders give their components (drawn as ellipses, Fig. 14; K is
        the summary's ``n_components``)."""
        return None

    def fitted_summary(self) -> dict[str, Any]:
        """Figures of the fitted encoder worth keeping in a run's ``summary.json``
        (under ``"encoder"``), e.g. how many latent dimensions a VAE uses.

        Returns:
            JSON-ready scalars; the default is none.
        """
        return {}

    # -- persistence (no pickle: see lfbd.encoders.save_encoder) ----------------

    def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """What ``fit`` learned, as plain data: JSON-ready values and named arrays.

        With the hyper-parameters (``get_params()``), this rebuilds the fitted
        encoder through [`set_state()`][lfbd.encoders.Encoder.set_state];
        [`lfbd.encoders.save_encoder()`][lfbd.encoders.save_encoder] writes it as JSON
        plus ``.npz`` (never a pickle). The default covers every fitted attribute
        (public, trailing underscore) that is a numpy array, a number, a string, a bool,
        None, or a list / dict of those. An encoder whose fitted state holds other
        objects (a scikit-learn estimator, a torch module) overrides both methods.

        Returns:
            ``(meta, arrays)``: ``{attribute: JSON value}`` and
            ``{attribute: ndarray}`` (numeric or bool dtypes only).

        Raises:
            TypeError: A fitted attribute of another type (override the hook).
        """
        meta: dict[str, Any] = {}
        arrays: dict[str, np.ndarray] = {}
        for name, value in vars(self).items():
            if not name.endswith("_") or name.startswith("_"):
                continue
            if isinstance(value, np.ndarray):
                arrays[name] = value
            elif _is_plain(value):
                meta[name] = value.item() if isinstance(value, np.generic) else value
            else:
                raise TypeError(
                    f"{type(self).__name__}.{name} is a {type(value).__name__}, "
                    "which the default get_state cannot save as plain data; "
                    "override get_state() and set_state()."
                )
        return meta, arrays

    def set_state(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Encoder:
        """Restores what [`get_state()`][lfbd.encoders.Encoder.get_state] returned on an
        encoder built with the same
        hyper-parameters; returns ``self``."""
        for name, value in {**meta, **arrays}.items():
            if not name.endswith("_") or name.startswith("_"):
                raise ValueError(f"{name!r} is not a fitted attribute name.")
            setattr(self, name, value)
        return self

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


def _is_plain(value: Any) -> bool:
    """Whether ``value`` is JSON data (numpy scalars included)."""
    if value is None or isinstance(value, bool | int | float | str | np.generic):
        return not isinstance(value, np.generic) or value.dtype.kind in "biuf"
    if isinstance(value, list | tuple):
        return all(_is_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and _is_plain(v) for k, v in value.items())
    return False
