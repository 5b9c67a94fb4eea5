"""The encoder interface."""

from __future__ import annotations

import abc
import functools
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator

from lfbd.encoders._estimator_state import (
    MARKERS,
    from_plain,
    holds_markers,
    to_plain,
)
from lfbd.measure_space import MeasureSpace
from lfbd.registry import _plugins as plugins
from lfbd.trajectories import Trajectories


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

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Makes a subclass's ``__init__`` check the parameters it declares
        ([`lfbd.registry.check_parameters()`][lfbd.registry.check_parameters]) once
        the outermost ``__init__`` has set them."""
        super().__init_subclass__(**kwargs)
        if "__init__" in vars(cls):
            cls.__init__ = _checked_init(vars(cls)["__init__"])  # type: ignore[method-assign]

    def set_params(self, **params: Any) -> Encoder:
        """scikit-learn's ``set_params``, then the declared parameter checks."""
        super().set_params(**params)
        plugins.check_parameters(self)
        return self

    @abc.abstractmethod
    def fit(self, demos: Trajectories) -> Encoder:
        """Fits the encoder to demonstrations; returns ``self``."""

    @abc.abstractmethod
    def encode_and_score(
        self, trajectories: Trajectories
    ) -> tuple[np.ndarray, np.ndarray]:
        """Codes and average log-likelihoods in one pass.

        Returns:
            ``(codes, log_likelihood)`` of shapes ``(n, d_z)`` and ``(n,)``.
        """

    def encode(self, trajectories: Trajectories) -> np.ndarray:
        """``(n, d_z)`` codes of ``n`` trajectories."""
        return self.encode_and_score(trajectories)[0]

    def log_likelihood(self, trajectories: Trajectories) -> np.ndarray:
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

    # -- persistence (no pickle: see lfbd.store.save_encoder) ----------------

    def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """What ``fit`` learned, as plain data: JSON-ready values and named arrays.

        With the hyper-parameters (``get_params()``), this rebuilds the fitted
        encoder through [`set_state()`][lfbd.encoders.Encoder.set_state];
        [`lfbd.store.save_encoder()`][lfbd.store.save_encoder] writes it as JSON
        plus ``.npz`` (never a pickle). The default covers every fitted attribute
        (public, trailing underscore) that is a numpy array, a number, a string, a bool,
        None, a fitted scikit-learn estimator of a public scikit-learn module
        (``KMeans``, ``GaussianMixture``, ``PCA``, ``StandardScaler``, a ``Pipeline``
        of them, ...: saved as its attributes, see
        `lfbd.encoders._estimator_state`), or a list / tuple / dict of those. An
        encoder whose fitted state holds other objects (a torch module, a third
        party's estimator) overrides both methods.

        Returns:
            ``(meta, arrays)``: ``{attribute: JSON value}`` and
            ``{name: ndarray}`` (numeric or bool dtypes only; an estimator's arrays
            are named ``attribute.field``).

        Raises:
            TypeError: A fitted attribute of another type; the message names it,
                its type and the fix.
        """
        meta: dict[str, Any] = {}
        arrays: dict[str, np.ndarray] = {}
        for name, value in vars(self).items():
            if not name.endswith("_") or name.startswith("_"):
                continue
            if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
                arrays[name] = value
            elif _is_plain(value):
                meta[name] = value.item() if isinstance(value, np.generic) else value
            else:
                try:
                    meta[name] = to_plain(value, name, arrays)
                except TypeError as error:
                    within = str(error).rstrip(".")  # names the part at fault
                    plain = within.endswith("cannot be saved as plain data")
                    top = plain and within.startswith(f"{name} is a ")
                    inside = "" if top else f" ({within})"
                    raise TypeError(
                        f"{type(self).__name__}.{name} is a {type(value).__name__}, "
                        f"which the default get_state cannot save as plain "
                        f"data{inside}; keep numbers, numeric arrays or scikit-learn "
                        "estimators, or override get_state() and set_state()."
                    ) from None
        return meta, arrays

    def set_state(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Encoder:
        """Restores what [`get_state()`][lfbd.encoders.Encoder.get_state] returned on an
        encoder built with the same
        hyper-parameters; returns ``self``.

        Raises:
            ValueError: A name that is not a fitted attribute's, or a saved
                estimator that is malformed or not a public scikit-learn class.
        """
        restored: dict[str, Any] = {}
        for name, value in meta.items():
            _check_fitted_name(name)
            restored[name] = (
                from_plain(value, arrays) if holds_markers(value) else value
            )
        for name, array in arrays.items():
            if "." in name:  # an estimator's array, placed by from_plain
                if name.partition(".")[0] not in meta:
                    raise ValueError(f"array {name!r} belongs to no saved attribute.")
                continue
            _check_fitted_name(name)
            restored[name] = array
        for name, value in restored.items():
            setattr(self, name, value)
        return self


def _checked_init(init: Callable[..., None]) -> Callable[..., None]:
    """``init``, followed by the declared parameter checks when it is the
    ``__init__`` of the object's own class (not a parent's, called through
    ``super()`` before the subclass has set its parameters)."""

    @functools.wraps(init)
    def checked(self: Encoder, *args: Any, **kwargs: Any) -> None:
        init(self, *args, **kwargs)
        if type(self).__init__ is checked:
            plugins.check_parameters(self)

    return checked


def _check_fitted_name(name: Any) -> None:
    if not isinstance(name, str) or not name.endswith("_") or name.startswith("_"):
        raise ValueError(f"{name!r} is not a fitted attribute name.")


def _is_plain(value: Any) -> bool:
    """Whether ``value`` is JSON data (numpy scalars included)."""
    if value is None or isinstance(value, bool | int | float | str | np.generic):
        return not isinstance(value, np.generic) or value.dtype.kind in "biuf"
    if isinstance(value, list | tuple):
        return all(_is_plain(v) for v in value)
    if isinstance(value, dict):
        return all(
            isinstance(k, str) and k not in MARKERS and _is_plain(v)
            for k, v in value.items()
        )
    return False
