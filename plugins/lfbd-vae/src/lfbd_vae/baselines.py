"""The paper's learning baselines, computed beside a run's archive.

Three ways to get behaviour from the same demonstrations without LfBD, and what
they give (the paper's Sec. 2.1, Sec. 5, App. A.2.1):

- **VAE as a generator** (Fig. 7): a VAE trained on the demonstrations and one
  trained on the archive's valid trajectories (read from ``lfbd export``'s dataset,
  the augmentation path of App. A.8); ``--samples`` draws from each prior, decoded:
  the share that is valid, the share per mode, and how many distinct top-m codes
  they cover.
- **GMR** (Fig. 11, the ``gmr`` package): a Gaussian mixture over (time, state)
  fitted on all demonstrations, and one per mode; the regression's predicted path
  (conditional mean) with its 95 % band, and whether the path is valid. The paper:
  on multimodal demonstrations the prediction is mean-seeking and runs into the
  obstacle; on single-mode ones it is valid.
- **GAN** (Fig. 12): a generator (7-D noise, hidden 128-64-32) and a discriminator
  (hidden 128-32-8) trained on the archive's valid trajectories; every ``--gan-every``
  steps, the share of ``--samples`` samples per mode. The paper: it collapses to
  one mode.

Validity needs an environment that can judge a state trajectory on its own
(``Environment.validate_states``, e.g. planning), modes one that labels them
(``Environment.modes``); other environments get "n/a".

``lfbd baselines RUN`` ([`lfbd_vae.baselines_command`][lfbd_vae.baselines_command])
runs all three and writes what they give.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
import torch
from torch import nn

from lfbd import Run
from lfbd.encoders import GMMTopMEncoder
from lfbd.envs import Environment
from lfbd.trajectories import TrajectoryBatch, resample
from lfbd_vae._encoder import VAEEncoder
from lfbd_vae._model import mlp, share_threads

__all__ = ["N_POINTS", "gan_baseline", "gmr_baseline", "vae_generator"]

N_POINTS = 50
#: Decimals the posterior means are rounded to before unique encodings are counted
#: (Fig. 7 E): two codes closer than this on every latent dimension are one encoding.
ENCODING_DECIMALS = 1


# -- shared measures of a set of trajectories ----------------------------------------


def _describe(
    env: Environment, trajectories: np.ndarray, codes: GMMTopMEncoder
) -> dict[str, Any]:
    """Valid share, share per mode and distinct top-m codes of ``(n, T, d)``."""
    batch = TrajectoryBatch.from_array(trajectories)
    valid = env.validate_states(batch)
    modes = env.modes(batch)
    return {
        "n": len(trajectories),
        "valid_share": None if valid is None else float(np.mean(valid)),
        "mode_share": None if modes is None else _shares(modes),
        "distinct_codes": len(np.unique(codes.encode(batch), axis=0)),
    }


def _shares(labels: np.ndarray) -> dict[str, float]:
    counts = Counter(str(label) for label in labels)
    return {label: counts[label] / len(labels) for label in sorted(counts)}


def _code_encoder(run: Run) -> GMMTopMEncoder:
    """The run's own encoder when it gives top-m codes, else one of K=20, m=6."""
    if isinstance(run.encoder, GMMTopMEncoder):
        return run.encoder
    return GMMTopMEncoder(n_components=20, m=6).fit(run.demos)


# -- VAE as a generator (Fig. 7) -------------------------------------------------------


def vae_generator(
    run: Run,
    archive_trajectories: TrajectoryBatch,
    *,
    samples: int = 1000,
    iterations: int = 30_000,
    seed: int = 0,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Trains a VAE on the demonstrations and one on the archive's trajectories and
    describes ``samples`` decoded prior draws of each.

    Returns:
        ``(figures, arrays)``: per training set its description (`_describe()`)
        and its own encoder's unique encodings of the samples (`_own_encodings()`,
        Fig. 7 E), and the ``(samples, 50, d)`` decoded samples.
    """
    codes = _code_encoder(run)
    figures: dict[str, Any] = {}
    arrays: dict[str, np.ndarray] = {}
    sources = {"demonstrations": run.demos, "archive": archive_trajectories}
    for name, data in sources.items():
        vae = VAEEncoder(
            iterations=iterations,
            random_state=seed,
            batch_size=None if len(data) <= 256 else 256,
        ).fit(data)
        drawn = vae.sample(samples, seed=seed)
        figures[name] = {
            "trained_on": len(data),
            **_describe(run.environment, drawn, codes),
            **_own_encodings(vae, drawn),
        }
        arrays[name] = drawn
    figures["demonstrations_themselves"] = _describe(
        run.environment, resample(run.demos, N_POINTS), codes
    )
    figures["archive_itself"] = _describe(
        run.environment, resample(archive_trajectories, N_POINTS), codes
    )
    return figures, arrays


def _own_encodings(vae: VAEEncoder, drawn: np.ndarray) -> dict[str, Any]:
    """Fig. 7 B, D, E: the VAE's own encoder on its ``(n, P, d)`` samples: how many
    unique encodings (posterior means rounded to `ENCODING_DECIMALS`) they get, and
    how many latent dimensions the encoder uses (``active_dims_``)."""
    means, _ = vae.encode_and_score(drawn)
    rounded = np.round(means, ENCODING_DECIMALS)
    return {
        "unique_encodings": len(np.unique(rounded, axis=0)),
        "active_dims": int(vae.active_dims_),
    }


# -- GMR (App. A.2.1, Fig. 11) ---------------------------------------------------------


def _gmr_path(
    demos: TrajectoryBatch, n_components: int, seed: int
) -> dict[str, np.ndarray]:
    """GMR over (time, state): predicted ``(50, d)`` path and its 95 % band."""
    from gmr import GMM
    from sklearn.mixture import GaussianMixture

    points = resample(demos, N_POINTS)  # (n, P, d)
    n, length, dim = points.shape
    time = np.tile(np.linspace(0.0, 1.0, length), n)[:, None]
    data = np.hstack([time, points.reshape(-1, dim)])
    k = min(n_components, len(data))
    mixture = GaussianMixture(k, covariance_type="full", random_state=seed).fit(data)
    gmm = GMM(
        n_components=k,
        priors=mixture.weights_,
        means=mixture.means_,
        covariances=mixture.covariances_,
        random_state=seed,
    )
    query = np.linspace(0.0, 1.0, length)
    mean = np.empty((length, dim))
    std = np.empty((length, dim))
    for i, t in enumerate(query):
        moments = gmm.condition([0], np.array([t])).to_mvn()
        mean[i] = moments.mean
        std[i] = np.sqrt(np.diag(moments.covariance))
    return {"mean": mean, "lower": mean - 1.96 * std, "upper": mean + 1.96 * std}


def gmr_baseline(
    run: Run, *, n_components: int = 20, seed: int = 0
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """GMR on all demonstrations (``n_components``) and on each mode's
    (``n_components // 2``, the paper's 20 / 10); validity of each predicted path."""
    env = run.environment
    demos = run.demos
    groups: dict[str, TrajectoryBatch] = {"all": demos}
    modes = env.modes(demos)
    if modes is not None:
        for mode in sorted(set(modes.tolist())):
            picked = [demos[int(i)] for i in np.flatnonzero(modes == mode)]
            groups[f"mode {mode}"] = TrajectoryBatch.from_list(picked)
    figures: dict[str, Any] = {}
    arrays: dict[str, np.ndarray] = {}
    for name, group in groups.items():
        k = n_components if name == "all" else max(1, n_components // 2)
        path = _gmr_path(group, k, seed)
        batch = TrajectoryBatch.from_array(path["mean"][None])
        valid = env.validate_states(batch)
        labels = env.modes(batch)
        figures[name] = {
            "demonstrations": len(group),
            "components": k,
            "valid": None if valid is None else bool(valid[0]),
            "mode": None if labels is None else str(labels[0]),
            "band_width_mean": float(np.mean(path["upper"] - path["lower"])),
        }
        for key, value in path.items():
            arrays[f"{name}/{key}"] = value
    return figures, arrays


# -- GAN (App. A.2.1, Fig. 12) ---------------------------------------------------------


def gan_baseline(
    run: Run,
    trajectories: TrajectoryBatch,
    *,
    iterations: int = 23_000,
    every: int = 1000,
    samples: int = 1000,
    batch_size: int = 128,
    seed: int = 0,
) -> tuple[dict[str, Any], list[dict[str, Any]], np.ndarray]:
    """Trains a GAN on ``trajectories`` (resampled to 50 states, standardised).

    Returns:
        ``(figures, history, final_samples)``: the final samples' description and
        the archive's own; one row per ``every`` steps (step, valid share, share
        per mode, losses); the last ``(samples, 50, d)`` samples.
    """
    share_threads()
    env = run.environment
    points = resample(trajectories, N_POINTS)
    n, length, dim = points.shape
    mean = points.reshape(-1, dim).mean(0)
    scale = points.reshape(-1, dim).std(0) + 1e-12
    real = torch.from_numpy(((points - mean) / scale).reshape(n, -1).astype(np.float32))
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        generator = mlp(
            [7, 128, 64, 32, length * dim], nn.LeakyReLU, negative_slope=0.2
        )
        discriminator = mlp(
            [length * dim, 128, 32, 8, 1], nn.LeakyReLU, negative_slope=0.2
        )
    noise_source = torch.Generator().manual_seed(seed)
    opt_g = torch.optim.Adam(generator.parameters(), lr=2e-4, betas=(0.5, 0.999))
    opt_d = torch.optim.Adam(discriminator.parameters(), lr=2e-4, betas=(0.5, 0.999))
    loss = nn.BCEWithLogitsLoss()
    ones = torch.ones(batch_size, 1)
    zeros = torch.zeros(batch_size, 1)
    codes = _code_encoder(run)

    def draw(count: int, rng: torch.Generator) -> np.ndarray:
        with torch.inference_mode():
            z = torch.randn((count, 7), generator=rng)
            flat = generator(z).numpy().astype(np.float64)
        return flat.reshape(count, length, dim) * scale + mean

    history: list[dict[str, Any]] = []
    for step in range(1, iterations + 1):
        picked = torch.randint(n, (batch_size,), generator=noise_source)
        fake = generator(torch.randn((batch_size, 7), generator=noise_source))
        opt_d.zero_grad()
        d_loss = loss(discriminator(real[picked]), ones) + loss(
            discriminator(fake.detach()), zeros
        )
        d_loss.backward()
        opt_d.step()
        opt_g.zero_grad()
        g_loss = loss(discriminator(fake), ones)
        g_loss.backward()
        opt_g.step()
        if step % every == 0 or step == iterations:
            drawn = draw(samples, torch.Generator().manual_seed(seed + 1))
            row = {
                "step": step,
                "d_loss": d_loss.item(),
                "g_loss": g_loss.item(),
                **_describe(env, drawn, codes),
            }
            history.append(row)
    final = draw(samples, torch.Generator().manual_seed(seed + 1))
    figures = {
        "trained_on": n,
        "iterations": iterations,
        "final": _describe(env, final, codes),
        "archive_itself": _describe(env, points, codes),
    }
    return figures, history, final
