"""The ``vae`` encoder: a trajectory's code is its VAE posterior mean (Fig. 7)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
import torch
from pydantic import Field
from sklearn.utils.validation import check_is_fitted

from lfbd.encoders import Encoder, MeasureSpace
from lfbd.trajectories import check_trajectories, resample
from lfbd_vae._model import DEFAULT_THREADS, VAE, flushing_subnormals, share_threads

__all__ = ["VAEEncoder"]

#: Rows per forward pass. Every pass has exactly this many rows (the last one padded),
#: so a trajectory's code never depends on the batch it came in (batch-split
#: invariance holds bit for bit, whatever matrix kernel the batch size would pick).
CHUNK = 2048
#: Posterior-mean variance over the demonstrations above which a latent dimension
#: counts as active (Burda et al., 2016).
ACTIVE_VARIANCE = 0.01


class VAEEncoder(Encoder):
    """Code = the posterior mean of a variational autoencoder trained on the
    demonstrations.

    Each trajectory is resampled to ``n_points`` states (evenly in time, or evenly
    along the path with ``resample="arc_length"``), so trajectories of any length
    are encoded (the paper's VAE took fixed-length ones only), standardised per state
    coordinate with the demonstrations' mean and spread, and flattened to one
    ``n_points * state_dim`` vector. An MLP (hidden widths ``hidden``, ReLU) maps it
    to a diagonal Gaussian posterior over ``latent_dim`` dimensions; the decoder
    mirrors it, with one learned noise scale per output. Training maximises the ELBO
    with Adam, one reparameterised sample per trajectory and step, for
    ``iterations`` steps (full-batch unless ``batch_size``), seeded by
    ``random_state`` (deterministic on the CPU), with float subnormals flushed to
    zero on the training thread (``lfbd_vae._model.flushing_subnormals``). Weights and
    arithmetic are float32; codes and likelihoods are returned as float64 arrays.

    - **Codes** ``(n, code_dim)``: the posterior means (``code_dim = latent_dim``)
      or their principal coordinates (``code_space="principal"``), continuous. The
      measure space is the box ``[-code_bound, code_bound]`` per dimension (the
      prior N(0, I), and the whitened principal coordinates of the demonstrations,
      put most of their mass inside ±3), widened to hold every demonstration's
      code; codes outside fall into the archive's edge cells. Use
      the ``cvt`` or ``grid`` archive (``hashed`` takes integer codes only).
    - **log_likelihood** ``(n,)``: the ELBO at the posterior mean (``z = mu``:
      ``log p(x | mu) - KL(q(z | x) || p(z))``) divided by ``n_points``: a per-state
      lower bound of the log-likelihood, higher for more demonstration-like paths.
    - **distance**: Euclidean distance between codes.

    Args:
        latent_dim: Code length ``d_z`` (6, as the paper's top-m codes).
        n_points: States each trajectory is resampled to.
        resample: ``"time"`` or ``"arc_length"``.
        hidden: Encoder hidden widths (App. A.3.1: 256, 128, 64, 64, 32).
        iterations: Adam steps (the paper: 30000).
        learning_rate: Adam's step size.
        batch_size: Trajectories per step, drawn at random (seeded); None: all of
            them every step (the demonstrations are few).
        beta: Weight of the KL term in the training loss (a beta-VAE; 1: the plain
            ELBO). Trained on a few demonstrations, most latent dimensions of a
            plain VAE collapse onto the prior, so that different trajectories get
            nearly the same code (the paper's Fig. 7 B/D); beta < 1 keeps more of
            them in use. The likelihood reported is always the plain ELBO.
        free_bits: Nats of KL each latent dimension keeps for free (0: none): the
            training loss floors each dimension's batch-mean KL at this value, so
            no dimension is pushed onto the prior (Kingma et al., 2016). With
            ``free_bits=1.0`` (the shipped configs) all six latent dimensions of
            the planning VAE stay in use (``active_dims_``) where the plain ELBO
            keeps two.
        code_space: ``"latent"``: the codes are the posterior means themselves;
            ``"principal"``: the posterior means projected onto the principal
            directions of the demonstrations' posterior means that hold
            ``code_variance`` of their variance, each scaled to unit variance over
            the demonstrations (a whitening PCA fitted once, at ``fit``). Even with
            every dimension in use, a VAE's codes of trajectories lie near a
            low-dimensional subspace of the latent space (for the planning VAE,
            three directions hold 99 % of the variance); a CVT archive over the
            whole latent box then reaches only the few hundred cells that subspace
            crosses, while one over the principal box fills.
        code_variance: Share of the demonstrations' code variance the principal
            directions keep (``code_space="principal"``).
        code_bound: Half-width of the measure space's box, in standard deviations
            (of the prior, or of the demonstrations' codes along each principal
            direction), widened to hold every demonstration's code.
        random_state: Seed of the weights' initialisation and of the training noise.
        threads: torch intra-op threads for training and encoding, at most the
            process's share of the cores
            ([`lfbd.utils.cpu_share`][lfbd.utils.cpu_share]); ``None``: the
            whole share. One by default: the networks are small, a second thread
            gains about 10 % on a quiet machine and spins against any process
            beside it.
    """

    score_label: ClassVar[str] = "ELBO per state"

    def __init__(
        self,
        *,
        latent_dim: Annotated[int, Field(gt=0)] = 6,
        n_points: Annotated[int, Field(ge=2)] = 50,
        resample: Literal["time", "arc_length"] = "time",
        hidden: Sequence[Annotated[int, Field(gt=0)]] = (256, 128, 64, 64, 32),
        iterations: Annotated[int, Field(ge=0)] = 30_000,
        learning_rate: Annotated[float, Field(gt=0)] = 1e-3,
        batch_size: Annotated[int, Field(gt=0)] | None = None,
        beta: Annotated[float, Field(gt=0)] = 1.0,
        free_bits: Annotated[float, Field(ge=0)] = 0.0,
        code_space: Literal["latent", "principal"] = "latent",
        code_variance: Annotated[float, Field(gt=0, lt=1)] = 0.99,
        code_bound: Annotated[float, Field(gt=0)] = 3.0,
        random_state: int = 0,
        threads: Annotated[int, Field(gt=0)] | None = DEFAULT_THREADS,
    ) -> None:
        self.latent_dim = latent_dim
        self.n_points = n_points
        self.resample = resample
        self.hidden = hidden
        self.iterations = iterations
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.beta = beta
        self.free_bits = free_bits
        self.code_space = code_space
        self.code_variance = code_variance
        self.code_bound = code_bound
        self.random_state = random_state
        self.threads = threads

    # -- fitting ------------------------------------------------------------------

    def _new_module(self, input_dim: int) -> VAE:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.random_state)
            return VAE(input_dim, self.latent_dim, list(self.hidden))

    def fit(self, demos) -> VAEEncoder:
        """Trains the VAE on the ``n`` demonstrations; returns ``self``."""
        share_threads(self.threads)
        batch = check_trajectories(demos, what="demonstrations")
        if len(batch) == 0:
            raise ValueError("demonstrations: at least one trajectory is needed.")
        points = resample(batch, self.n_points, by=self.resample)  # (n, P, d)
        self.state_dim_ = int(batch.state_dim)
        self.mean_ = points.reshape(-1, self.state_dim_).mean(axis=0)
        spread = points.reshape(-1, self.state_dim_).std(axis=0)
        self.scale_ = np.where(spread > 0, spread, 1.0)
        x = torch.from_numpy(self._flatten(points))
        module = self._new_module(x.shape[1])
        # The fused (one-kernel) Adam: on a network this small the optimiser's
        # per-tensor overhead is a third of a step.
        optimiser = torch.optim.Adam(
            module.parameters(), lr=self.learning_rate, fused=True
        )
        generator = torch.Generator().manual_seed(self.random_state)
        start = time.perf_counter()
        module.train()
        with flushing_subnormals():
            self._train(module, optimiser, x, generator)
        module.eval()
        self.module_ = module
        self.fit_seconds_ = time.perf_counter() - start
        codes = self._posterior_means(points)
        # Latent dimensions in use: the demonstrations' posterior means vary by
        # more than 0.01 along them (the "active units" of Burda et al., 2016).
        self.active_dims_ = int((codes.var(axis=0) > ACTIVE_VARIANCE).sum())
        if self.code_space == "principal":
            self._fit_principal(codes)
            codes = self._to_code(codes)
        self.low_ = np.minimum(-self.code_bound, codes.min(axis=0))
        self.high_ = np.maximum(self.code_bound, codes.max(axis=0))
        return self

    def _train(
        self,
        module: VAE,
        optimiser: torch.optim.Optimizer,
        x: torch.Tensor,
        generator: torch.Generator,
    ) -> None:
        """``iterations`` Adam steps on the ``(n, n_points * state_dim)`` rows."""
        full = self.batch_size is None or self.batch_size >= len(x)
        for _ in range(self.iterations):
            optimiser.zero_grad()
            if full:
                rows = x
            else:
                picked = torch.randint(len(x), (self.batch_size,), generator=generator)
                rows = x[picked]
            loss = (
                module.free_bits_loss(
                    rows, generator, beta=self.beta, free_bits=self.free_bits
                )
                / self.n_points
            )
            loss.backward()
            optimiser.step()

    def _fit_principal(self, codes: np.ndarray) -> None:
        """The whitening PCA of the ``(n, latent_dim)`` demonstrations' codes:
        ``code_mean_`` ``(latent_dim,)`` and ``code_axes_`` ``(k, latent_dim)``."""
        from sklearn.decomposition import PCA

        if len(codes) < 2 or not np.any(codes.var(axis=0) > 0):
            raise ValueError(
                "code_space='principal' needs demonstrations whose codes vary; "
                "these all have the same code."
            )
        pca = PCA(n_components=self.code_variance, svd_solver="full").fit(codes)
        self.code_mean_ = pca.mean_
        self.code_axes_ = pca.components_ / np.sqrt(pca.explained_variance_)[:, None]

    def _to_code(self, mu: np.ndarray) -> np.ndarray:
        """``(n, latent_dim)`` posterior means -> ``(n, code_dim)`` codes."""
        if self.code_space != "principal":
            return mu
        return (mu - self.code_mean_) @ self.code_axes_.T

    @property
    def code_dim_(self) -> int:
        """Length of a code: ``latent_dim``, or the principal directions kept."""
        check_is_fitted(self, "module_")
        return len(self.low_)

    def fitted_summary(self) -> dict[str, Any]:
        """Figures of the fitted VAE for the run's ``summary.json``."""
        check_is_fitted(self, "module_")
        return {
            "latent_dim": int(self.latent_dim),
            "active_dims": self.active_dims_,
            "code_dim": self.code_dim_,
        }

    # -- encoding -----------------------------------------------------------------

    def _flatten(self, points: np.ndarray) -> np.ndarray:
        """``(n, P, d)`` resampled trajectories -> ``(n, P * d)`` standardised."""
        standard = (points - self.mean_) / self.scale_
        return np.ascontiguousarray(standard.reshape(len(points), -1), np.float32)

    def _passes(self, points: np.ndarray):
        """Yields ``(rows, mu, elbo)`` per fixed-size forward pass."""
        x = self._flatten(points)
        padded = np.zeros((CHUNK, x.shape[1]), dtype=np.float32)
        share_threads(self.threads)
        with torch.inference_mode():
            for begin in range(0, len(x), CHUNK):
                rows = x[begin : begin + CHUNK]
                padded[: len(rows)] = rows
                chunk = torch.from_numpy(padded)
                mu, log_var = self.module_.posterior(chunk)
                elbo = self.module_.log_likelihood(chunk, mu) - VAE.kl(mu, log_var)
                yield len(rows), mu.numpy().astype(np.float64), elbo.numpy()

    def _posterior_means(self, points: np.ndarray) -> np.ndarray:
        parts = [mu[:rows].copy() for rows, mu, _ in self._passes(points)]
        return np.concatenate(parts) if parts else np.empty((0, self.latent_dim))

    def encode_and_score(self, trajectories) -> tuple[np.ndarray, np.ndarray]:
        """``(codes (n, code_dim), log_likelihood (n,))``: posterior means (or their
        principal coordinates, see ``code_space``) and the per-state ELBO at the
        mean."""
        check_is_fitted(self, "module_")
        batch = check_trajectories(trajectories, self.state_dim_, what="trajectories")
        if len(batch) == 0:
            return np.empty((0, self.code_dim_)), np.empty(0)
        points = resample(batch, self.n_points, by=self.resample)
        codes, scores = [], []
        for rows, mu, elbo in self._passes(points):
            codes.append(mu[:rows].copy())
            scores.append(elbo[:rows].astype(np.float64) / self.n_points)
        return self._to_code(np.concatenate(codes)), np.concatenate(scores)

    def sample(self, n: int, seed: int = 0) -> np.ndarray:
        """``(n, n_points, state_dim)`` trajectories decoded from ``n`` draws of the
        prior N(0, I): the VAE as a generator."""
        check_is_fitted(self, "module_")
        generator = torch.Generator().manual_seed(seed)
        z = torch.randn((n, self.latent_dim), generator=generator)
        with torch.inference_mode():
            x = self.module_.decoder(z).numpy().astype(np.float64)
        points = x.reshape(n, self.n_points, self.state_dim_)
        return points * self.scale_ + self.mean_

    @property
    def measure_space(self) -> MeasureSpace:
        check_is_fitted(self, "module_")
        return MeasureSpace(low=self.low_, high=self.high_, discrete=False)

    def distance(self, z_a: np.ndarray, z_b: np.ndarray) -> np.ndarray:
        """Euclidean distance between codes, ``(...)``."""
        diff = np.asarray(z_a, dtype=np.float64) - np.asarray(z_b, dtype=np.float64)
        return np.sqrt((diff**2).sum(axis=-1))

    # -- persistence: weights as named float arrays, no pickle ----------------------

    def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        check_is_fitted(self, "module_")
        arrays = {
            f"weight.{name}": tensor.detach().numpy().copy()
            for name, tensor in self.module_.state_dict().items()
        }
        for name in ("mean_", "scale_", "low_", "high_", *self._code_arrays()):
            arrays[name] = getattr(self, name)
        meta = {
            "state_dim_": self.state_dim_,
            "fit_seconds_": self.fit_seconds_,
            "active_dims_": self.active_dims_,
        }
        return meta, arrays

    def _code_arrays(self) -> tuple[str, ...]:
        return ("code_mean_", "code_axes_") if self.code_space == "principal" else ()

    def set_state(
        self, meta: dict[str, Any], arrays: dict[str, np.ndarray]
    ) -> VAEEncoder:
        self.state_dim_ = int(meta["state_dim_"])
        self.fit_seconds_ = float(meta["fit_seconds_"])
        # absent from encoders saved before it was recorded
        active = meta.get("active_dims_")
        self.active_dims_ = None if active is None else int(active)
        for name in ("mean_", "scale_", "low_", "high_", *self._code_arrays()):
            if name not in arrays:
                raise ValueError(
                    f"the saved VAE has no {name!r}, which code_space="
                    f"{self.code_space!r} needs."
                )
            setattr(self, name, np.asarray(arrays[name], dtype=np.float64))
        if self.code_space == "principal" and (
            self.code_axes_.ndim != 2
            or self.code_axes_.shape != (len(self.low_), self.latent_dim)
            or self.code_mean_.shape != (self.latent_dim,)
        ):
            raise ValueError(
                "the saved VAE's principal axes do not fit its hyper-parameters."
            )
        module = self._new_module(self.n_points * self.state_dim_)
        weights = {
            key.removeprefix("weight."): torch.from_numpy(np.array(value))
            for key, value in arrays.items()
            if key.startswith("weight.")
        }
        try:
            module.load_state_dict(weights)
        except RuntimeError as error:
            raise ValueError(
                f"the saved VAE weights do not fit its hyper-parameters: {error}"
            ) from None
        module.eval()
        self.module_ = module
        return self
