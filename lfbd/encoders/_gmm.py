"""Shared machinery of the Gaussian-mixture encoders (Sec. 4.1, App. A.4).

A scikit-learn `GaussianMixture` is fitted on all demonstration
states. Encoding a batch then needs, for every state of every trajectory, the
weighted log-density of each mixture component. Calling sklearn once per trajectory
is dominated by per-call overhead, so
`GMMEncoderBase._state_log_prob()`
computes the same quantity directly from the fitted means and precision Cholesky factors
over all states of the batch at once, in chunks that bound memory.
"""

from __future__ import annotations

import inspect
import typing
from collections.abc import Callable, Sequence
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field
from scipy.special import logsumexp
from sklearn.mixture import GaussianMixture
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted
from threadpoolctl import threadpool_limits

from lfbd.encoders._base import Encoder
from lfbd.encoders._kernels import assign_trajectories
from lfbd.registry._constraints import NonNegativeFinite, PositiveInt, StrictBool
from lfbd.trajectories import TrajectoryBatch, check_trajectories

#: Code value of an unused position: a trajectory that visits fewer than ``m``
#: components has its remaining top-m positions set to this value.
SENTINEL = -1

# States per chunk of the numpy backend (bounds its (chunk, K, d) temporary).
_CHUNK_STATES = 1 << 15
# The mixture is fitted with BLAS's threads only on states of more dimensions than
# this. Measured at 2 dimensions only (the planning demonstrations, a 2-core machine
# beside other work: 5.3 s with 2 threads, 0.38 s with one); 32 is a guess at where
# threads start to pay.
_FIT_THREADED_FROM = 32

#: How states are assigned and scored: lfbd's numba kernels, numpy, or sklearn's own
#: ``predict`` / ``score`` per trajectory (same results).
Backend = Literal["numba", "numpy", "sklearn"]
#: scikit-learn's covariance types of a mixture.
CovarianceType = Literal["full", "tied", "diag", "spherical"]
#: The numbers of components ``n_components="auto"`` tries (at least one).
Candidates = Annotated[Sequence[PositiveInt], Field(min_length=1)]


def _state_shapes(k: int, d: int, covariance_type: str) -> dict[str, tuple[int, ...]]:
    """The shape of each array a saved mixture of ``k`` components over ``d``-D states
    holds (sklearn's storage per covariance type)."""
    covariance = {
        "full": (k, d, d),
        "tied": (d, d),
        "diag": (k, d),
        "spherical": (k,),
    }[covariance_type]
    return {
        "gmm.weights_": (k,),
        "gmm.means_": (k, d),
        "gmm.covariances_": covariance,
        "gmm.precisions_cholesky_": covariance,
        "bhattacharyya_": (k, k),
    }


def _as_full(matrices: np.ndarray, covariance_type: str, k: int, d: int) -> np.ndarray:
    """``(K, d, d)`` matrices from sklearn's per-covariance-type storage.

    ``matrices`` is a fitted mixture's ``covariances_`` or ``precisions_cholesky_``:
    ``(K, d, d)`` for "full", ``(d, d)`` for "tied", ``(K, d)`` for "diag" and ``(K,)``
    for "spherical".
    """
    if covariance_type == "full":
        return matrices
    if covariance_type == "tied":
        return np.broadcast_to(matrices, (k, d, d)).copy()
    if covariance_type == "diag":
        return matrices[:, :, None] * np.eye(d)[None]
    return matrices[:, None, None] * np.eye(d)[None]  # spherical


def _precisions(precisions_cholesky: np.ndarray, covariance_type: str) -> np.ndarray:
    """sklearn's ``precisions_`` from its ``precisions_cholesky_`` (same layout)."""
    if covariance_type == "full":
        return np.einsum("kij,klj->kil", precisions_cholesky, precisions_cholesky)
    if covariance_type == "tied":
        return precisions_cholesky @ precisions_cholesky.T
    return precisions_cholesky**2  # diag, spherical


def bhattacharyya_matrix(means: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """``(K, K)`` Bhattacharyya distances between Gaussians.

    Args:
        means: ``(K, d)`` component means.
        covariances: ``(K, d, d)`` component covariances.
    """
    mean_cov = 0.5 * (covariances[:, None] + covariances[None, :])  # (K, K, d, d)
    diff = means[:, None] - means[None, :]  # (K, K, d)
    solved = np.linalg.solve(mean_cov, diff[..., None])[..., 0]
    mahalanobis = 0.125 * np.sum(diff * solved, axis=-1)
    _, logdet_mean = np.linalg.slogdet(mean_cov)
    _, logdet = np.linalg.slogdet(covariances)
    log_term = 0.5 * (logdet_mean - 0.5 * (logdet[:, None] + logdet[None, :]))
    distance = mahalanobis + log_term
    np.fill_diagonal(distance, 0.0)
    return np.maximum(distance, 0.0)


class GMMEncoderBase(Encoder):
    """Fits the mixture and computes batched per-state assignments and densities.

    Args:
        n_components: Number of mixture components K, or ``"auto"`` to choose K by
            BIC among ``n_components_candidates`` (App. A.4).
        n_components_candidates: Candidate values of K for ``"auto"``.
        covariance_type: sklearn covariance type; ``"full"`` in the paper.
        random_state: Seed of the mixture fit.
        n_init: sklearn ``n_init``.
        max_iter: sklearn ``max_iter``.
        reg_covar: sklearn ``reg_covar``.
        backend: How batches are assigned to components: ``"numba"`` (a fused,
            parallel kernel; the default), ``"numpy"`` (chunked array arithmetic) or
            ``"sklearn"`` (one trajectory at a time through ``predict`` and
            ``score``; the slow reference). All three give the same codes and, to
            1e-9, the same log-likelihoods.
        standardize: Fit the mixture on standardised states: a scikit-learn
            `StandardScaler` fitted on the
            demonstration states (zero mean, unit variance per state dimension)
            transforms every state before it is assigned or scored, and is saved
            with the encoder. Log-likelihoods are then densities of the
            standardised states. Off by default (the paper's unscaled mixture);
            it matters where state dimensions have very different spreads (the
            highway's heading against its position).

    Attributes:
        gmm_: The fitted `GaussianMixture` (on standardised
            states under ``standardize``).
        scaler_: The fitted `StandardScaler`, or None
            without ``standardize``.
        n_components_: The number of components used (chosen one under ``"auto"``).
        bic_: ``{K: BIC}`` of the candidates tried (one entry without ``"auto"``).
        n_features_in_: State dimension seen in ``fit``.
        reference_log_likelihood_: Highest average log-likelihood of a demonstration.
        bhattacharyya_: ``(K, K)`` Bhattacharyya distances between components.
    """

    def __init__(
        self,
        *,
        n_components: PositiveInt | Literal["auto"] = 20,
        n_components_candidates: Candidates = tuple(range(2, 31)),
        covariance_type: CovarianceType = "full",
        random_state: int = 0,
        n_init: PositiveInt = 1,
        max_iter: PositiveInt = 200,
        reg_covar: NonNegativeFinite = 1e-6,
        backend: Backend = "numba",
        standardize: StrictBool = False,
    ) -> None:
        self.n_components = n_components
        self.n_components_candidates = n_components_candidates
        self.covariance_type = covariance_type
        self.random_state = random_state
        self.n_init = n_init
        self.max_iter = max_iter
        self.reg_covar = reg_covar
        self.backend = backend
        self.standardize = standardize

    # -- fitting --------------------------------------------------------------

    def _candidates(self) -> list[int]:
        """The numbers of components to try (declared positive: see __init__)."""
        if self.n_components == "auto":
            return sorted({int(k) for k in self.n_components_candidates})
        return [int(self.n_components)]

    def _mixture(self, k: int) -> GaussianMixture:
        """An unfitted sklearn mixture of ``k`` components with these settings."""
        return GaussianMixture(
            n_components=k,
            covariance_type=self.covariance_type,
            random_state=self.random_state,
            n_init=self.n_init,
            max_iter=self.max_iter,
            reg_covar=self.reg_covar,
        )

    def _fit_mixture(self, demos) -> TrajectoryBatch:
        batch = check_trajectories(demos, what="demonstrations")
        if len(batch) == 0:
            raise ValueError("No demonstrations to fit the encoder on.")
        self.scaler_ = StandardScaler().fit(batch.states) if self.standardize else None
        states = self._scaled(batch).states
        distinct = len(np.unique(states, axis=0))
        fits: dict[int, GaussianMixture] = {}
        bic: dict[int, float] = {}
        # BLAS threads gain nothing on small (d, d) covariances, and on a busy
        # machine their hand-offs slow the fit (see _FIT_THREADED_FROM).
        with threadpool_limits(1 if batch.state_dim <= _FIT_THREADED_FROM else None):
            for k in self._candidates():
                if k > distinct:
                    if not isinstance(self.n_components, str):
                        raise ValueError(
                            f"The demonstrations hold {len(states)} states but only "
                            f"{distinct} distinct ones, too few for a mixture of "
                            f"n_components={k} (are the demonstrations constant or "
                            "all the same?)."
                        )
                    continue
                gmm = self._mixture(k).fit(states)
                fits[k] = gmm
                bic[k] = float(gmm.bic(states))
        if not bic:
            raise ValueError(
                f"The demonstrations hold only {distinct} distinct states, too few "
                f"for any of n_components_candidates {list(self._candidates())}."
            )
        best = min(bic, key=lambda k: bic[k])
        self.gmm_ = fits[best]
        self.n_components_ = best
        self.bic_ = bic
        self.n_features_in_ = batch.state_dim
        self._prepare()
        k, d = self.gmm_.means_.shape
        # (in the mixture's own space: the distance does not change under scaling)
        self.bhattacharyya_ = bhattacharyya_matrix(
            self.gmm_.means_,
            _as_full(self.gmm_.covariances_, self.gmm_.covariance_type, k, d),
        )
        _, demo_log_likelihood = self._assign(batch)
        self.reference_log_likelihood_ = float(demo_log_likelihood.max())
        return batch

    def _scaled(self, batch: TrajectoryBatch) -> TrajectoryBatch:
        """``batch`` as the mixture sees it: standardised under ``standardize``."""
        scaler = getattr(self, "scaler_", None)  # (None: or from before the option)
        if scaler is None:
            return batch
        return TrajectoryBatch(scaler.transform(batch.states), batch.offsets)

    def state_regions(self) -> tuple[np.ndarray, np.ndarray]:
        """The fitted components' means and covariances, in state units."""
        return self.component_means(), self.component_covariances()

    def component_means(self) -> np.ndarray:
        """``(k, d)`` mean of every fitted mixture component, in state units."""
        check_is_fitted(self, "gmm_")
        means = self.gmm_.means_
        scaler = getattr(self, "scaler_", None)
        return means if scaler is None else scaler.inverse_transform(means)

    def component_covariances(self) -> np.ndarray:
        """``(k, d, d)`` covariance of every fitted mixture component in state units,
        whatever the ``covariance_type`` (for drawing the components, Fig. 14)."""
        check_is_fitted(self, "gmm_")
        k, d = self.gmm_.means_.shape
        full = _as_full(self.gmm_.covariances_, self.gmm_.covariance_type, k, d)
        scaler = getattr(self, "scaler_", None)
        if scaler is None:
            return full
        return full * scaler.scale_[None, :, None] * scaler.scale_[None, None, :]

    def _prepare(self) -> None:
        """The kernels' precomputed arrays, from the fitted mixture."""
        k, d = self.gmm_.means_.shape
        kind = self.gmm_.covariance_type
        self._precision_cholesky = _as_full(self.gmm_.precisions_cholesky_, kind, k, d)
        self._log_det = np.sum(
            np.log(np.diagonal(self._precision_cholesky, axis1=1, axis2=2)), axis=1
        )
        self._stacked_precision_cholesky = np.ascontiguousarray(
            self._precision_cholesky.transpose(1, 0, 2).reshape(d, -1)
        )
        self._projected_means = np.einsum(
            "kd,kde->ke", self.gmm_.means_, self._precision_cholesky
        )
        self._log_weights = np.log(self.gmm_.weights_)
        self._constant = self._log_weights + self._log_det - 0.5 * d * np.log(2 * np.pi)

    # -- persistence ----------------------------------------------------------------

    _MIXTURE_ARRAYS = ("weights_", "means_", "covariances_", "precisions_cholesky_")
    _SCALER_ARRAYS = ("mean_", "scale_", "var_")

    def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The fitted mixture as plain arrays plus JSON (see
        [`Encoder.get_state()`][lfbd.encoders.Encoder.get_state]).

        Arrays: the mixture's ``gmm.weights_``, ``gmm.means_``, ``gmm.covariances_``,
        ``gmm.precisions_cholesky_`` and ``bhattacharyya_`` (and the scaler's
        ``scaler.mean_``, ``scaler.scale_``, ``scaler.var_`` under ``standardize``);
        JSON: ``n_components_``,
        ``bic_`` (as ``[[K, BIC], ...]``), ``n_features_in_``,
        ``reference_log_likelihood_`` and the mixture's convergence figures.
        """
        check_is_fitted(self, "gmm_")
        gmm = self.gmm_
        meta = {
            "n_components_": int(self.n_components_),
            "bic_": [[int(k), float(v)] for k, v in self.bic_.items()],
            "n_features_in_": int(self.n_features_in_),
            "reference_log_likelihood_": float(self.reference_log_likelihood_),
            "gmm": {
                "converged_": bool(gmm.converged_),
                "n_iter_": int(gmm.n_iter_),
                "lower_bound_": float(gmm.lower_bound_),
            },
        }
        arrays = {f"gmm.{name}": getattr(gmm, name) for name in self._MIXTURE_ARRAYS}
        arrays["bhattacharyya_"] = self.bhattacharyya_
        scaler = getattr(self, "scaler_", None)
        if scaler is not None:
            meta["scaler"] = {"n_samples_seen_": int(scaler.n_samples_seen_)}
            for name in self._SCALER_ARRAYS:
                arrays[f"scaler.{name}"] = getattr(scaler, name)
        return meta, arrays

    def set_state(
        self, meta: dict[str, Any], arrays: dict[str, np.ndarray]
    ) -> GMMEncoderBase:
        """Rebuilds the fitted mixture from
        [`get_state()`][lfbd.encoders.GMMEncoderBase.get_state]'s data."""
        k, d = int(meta["n_components_"]), int(meta["n_features_in_"])
        if k < 1 or d < 1:
            raise ValueError(f"The saved mixture has {k} components of dimension {d}.")
        # Every array's shape is checked before any kernel sees it: the numba
        # kernels index them without bounds checks.
        expected = _state_shapes(k, d, self.covariance_type)
        for name, shape in expected.items():
            value = np.asarray(arrays[name], dtype=np.float64)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ValueError(
                    f"The saved {name} has shape {value.shape}, expected {shape} of "
                    "finite values."
                )
        weights = np.asarray(arrays["gmm.weights_"], dtype=np.float64)
        if np.any(weights <= 0) or not np.isclose(weights.sum(), 1.0):
            raise ValueError(
                "The saved gmm.weights_ are not positive weights that sum to 1."
            )
        cholesky = _as_full(
            np.asarray(arrays["gmm.precisions_cholesky_"], dtype=np.float64),
            self.covariance_type,
            k,
            d,
        )
        if np.any(np.diagonal(cholesky, axis1=1, axis2=2) <= 0):
            raise ValueError(
                "The saved gmm.precisions_cholesky_ has a diagonal entry that is not "
                "positive (no Cholesky factor of a precision)."
            )
        gmm = self._mixture(k)
        for name in self._MIXTURE_ARRAYS:
            setattr(gmm, name, np.asarray(arrays[f"gmm.{name}"], dtype=np.float64))
        gmm.precisions_ = _precisions(gmm.precisions_cholesky_, self.covariance_type)
        gmm.converged_ = bool(meta["gmm"]["converged_"])
        gmm.n_iter_ = int(meta["gmm"]["n_iter_"])
        gmm.lower_bound_ = float(meta["gmm"]["lower_bound_"])
        gmm.n_features_in_ = d
        self.gmm_ = gmm
        self.n_components_ = k
        self.bic_ = {int(key): float(value) for key, value in meta["bic_"]}
        self.n_features_in_ = gmm.n_features_in_
        self.reference_log_likelihood_ = float(meta["reference_log_likelihood_"])
        self.bhattacharyya_ = np.asarray(arrays["bhattacharyya_"], dtype=np.float64)
        self.scaler_ = self._saved_scaler(meta, arrays)
        self._prepare()
        return self

    def _saved_scaler(
        self, meta: dict[str, Any], arrays: dict[str, np.ndarray]
    ) -> StandardScaler | None:
        saved = "scaler" in meta
        if bool(self.standardize) != saved:
            raise ValueError(
                f"The encoder is configured with standardize={self.standardize}, but "
                f"the saved one was fitted {'with' if saved else 'without'} a scaler."
            )
        if not saved:
            return None
        scaler = StandardScaler()
        for name in self._SCALER_ARRAYS:
            value = np.asarray(arrays[f"scaler.{name}"], dtype=np.float64)
            if value.shape != (self.n_features_in_,):
                raise ValueError(
                    f"The saved scaler's {name} has shape {value.shape}, expected "
                    f"({self.n_features_in_},)."
                )
            setattr(scaler, name, value)
        scaler.n_features_in_ = self.n_features_in_
        scaler.n_samples_seen_ = int(meta["scaler"]["n_samples_seen_"])
        return scaler

    # -- batched evaluation ---------------------------------------------------

    def _state_log_prob(self, states: np.ndarray) -> np.ndarray:
        """``(N, K)`` weighted log-densities ``log w_k + log N(s | μ_k, Σ_k)``.

        The same arithmetic as sklearn's ``_estimate_weighted_log_prob``, over all
        ``(N, d)`` states at once.
        """
        n, d = states.shape
        k = len(self._log_weights)
        # One BLAS product for all components: (N, d) @ (d, K*d) -> (N, K, d).
        projected = (states @ self._stacked_precision_cholesky).reshape(n, k, d)
        projected -= self._projected_means[None]
        squared = np.square(projected, out=projected).sum(axis=2)
        return self._constant - 0.5 * squared

    def _assign(self, batch: TrajectoryBatch) -> tuple[np.ndarray, np.ndarray]:
        """Per-trajectory component counts and average log-likelihood.

        Returns:
            ``(counts, log_likelihood)``: ``(n, K)`` int64 number of states of each
            trajectory assigned to each component (sklearn ``predict``), and ``(n,)``
            mean per-state log-density (sklearn ``score`` of each trajectory).
        """
        batch = self._scaled(batch)
        if self.backend == "numba":
            return assign_trajectories(
                batch.states,
                batch.offsets,
                self._precision_cholesky,
                self._projected_means,
                self._constant,
            )
        if self.backend == "sklearn":
            return self._assign_one_at_a_time(batch)
        return self._assign_numpy(batch)

    def _assign_numpy(self, batch: TrajectoryBatch) -> tuple[np.ndarray, np.ndarray]:
        n, k = len(batch), self.n_components_
        labels = np.empty(len(batch.states), dtype=np.int64)
        log_density = np.empty(len(batch.states))
        for start in range(0, len(batch.states), _CHUNK_STATES):
            chunk = batch.states[start : start + _CHUNK_STATES]
            weighted = self._state_log_prob(chunk)
            labels[start : start + len(chunk)] = np.argmax(weighted, axis=1)
            log_density[start : start + len(chunk)] = logsumexp(weighted, axis=1)
        owner = batch.trajectory_index
        counts = np.bincount(owner * k + labels, minlength=n * k).reshape(n, k)
        lengths = batch.lengths
        log_likelihood = np.bincount(owner, weights=log_density, minlength=n) / lengths
        return counts, log_likelihood

    def _assign_one_at_a_time(
        self, batch: TrajectoryBatch
    ) -> tuple[np.ndarray, np.ndarray]:
        k = self.n_components_
        counts = np.zeros((len(batch), k), dtype=np.int64)
        log_likelihood = np.empty(len(batch))
        for i, states in enumerate(batch):
            counts[i] = np.bincount(self.gmm_.predict(states), minlength=k)
            log_likelihood[i] = self.gmm_.score(states)
        return counts, log_likelihood

    def _check_batch(self, trajectories) -> TrajectoryBatch:
        check_is_fitted(self, "gmm_")
        states_dim = self.n_features_in_
        return check_trajectories(trajectories, states_dim, what="trajectories")

    def relative_likelihood(self, log_likelihood: np.ndarray) -> np.ndarray:
        """``exp(L - L_ref)``: average likelihood relative to the most typical demo.

        Args:
            log_likelihood: ``(n,)`` average log-likelihoods.

        Returns:
            ``(n,)`` values in ``(0, inf)``; 1 is as likely as the most likely
            demonstration.
        """
        check_is_fitted(self, "gmm_")
        return np.exp(np.asarray(log_likelihood) - self.reference_log_likelihood_)

    # -- distances ------------------------------------------------------------

    def ranked_distance(self, ranks_a: np.ndarray, ranks_b: np.ndarray) -> np.ndarray:
        """Mean Bhattacharyya distance between position-matched components.

        Args:
            ranks_a: ``(..., m)`` component indices (``SENTINEL`` for unused).
            ranks_b: ``(..., m)`` component indices, broadcastable against
                ``ranks_a``.

        Returns:
            ``(...)`` distances. Two unused positions cost 0; a component matched
            against an unused position costs the largest distance between any two
            components.
        """
        check_is_fitted(self, "gmm_")
        a = np.asarray(ranks_a).astype(np.int64)
        b = np.asarray(ranks_b).astype(np.int64)
        a, b = np.broadcast_arrays(a, b)
        missing_a, missing_b = a == SENTINEL, b == SENTINEL
        pair = self.bhattacharyya_[np.where(missing_a, 0, a), np.where(missing_b, 0, b)]
        worst = float(self.bhattacharyya_.max())
        pair = np.where(missing_a ^ missing_b, worst, pair)
        pair = np.where(missing_a & missing_b, 0.0, pair)
        return pair.mean(axis=-1)


def with_mixture_parameters(init: Callable[..., None]) -> Callable[..., None]:
    """Gives a subclass's ``__init__(self, *, <its own>, **mixture)`` the whole
    signature: its own keyword parameters, then `GMMEncoderBase`'s, annotations
    included. The mixture's parameters are written once, in `GMMEncoderBase`;
    scikit-learn's ``get_params``/``clone``, lfbd's parameter checks and ``help()``
    read the signature (``__signature__``) and see every one of them."""
    own = inspect.signature(init)
    base = inspect.signature(GMMEncoderBase.__init__)
    hints = typing.get_type_hints(GMMEncoderBase.__init__, include_extras=True)
    mixture = [
        p.replace(annotation=hints[name])
        for name, p in base.parameters.items()
        if name != "self"
    ]
    forwarded = {p.name for p in own.parameters.values() if p.kind is p.VAR_KEYWORD}
    kept = [p for p in own.parameters.values() if p.kind is not p.VAR_KEYWORD]
    signature = own.replace(parameters=[*kept, *mixture])
    init.__signature__ = signature  # type: ignore[attr-defined]
    own_hints = {k: v for k, v in init.__annotations__.items() if k not in forwarded}
    init.__annotations__ = {**own_hints, **{p.name: p.annotation for p in mixture}}
    return init
