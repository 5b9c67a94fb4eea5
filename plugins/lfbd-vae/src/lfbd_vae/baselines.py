"""``lfbd baselines RUN``: the paper's learning baselines beside a run's archive.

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

Writes ``RUN/baselines/``: ``table.md``, ``baselines.json`` (every figure),
``vae-samples.npz``, ``gmr.npz``, ``gan-modes.csv`` and the figures ``vae.png``,
``gmr.png``, ``gan.png``.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from lfbd.atomic import atomic_path, atomic_write_text
from lfbd.encoders import GMMTopMEncoder
from lfbd.envs import Environment
from lfbd.export import load_dataset, write_dataset
from lfbd.layout import RunLayout
from lfbd.results import Run
from lfbd.run_folder import RunFolder, load_run
from lfbd.trajectories import TrajectoryBatch, resample
from lfbd_vae._encoder import VAEEncoder
from lfbd_vae._model import mlp

__all__ = ["command", "gan_baseline", "gmr_baseline", "run_baselines", "vae_generator"]

N_POINTS = 50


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
        ``(figures, arrays)``: per training set its description (`_describe()`),
        and the ``(samples, 50, d)`` decoded samples.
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
        }
        arrays[name] = drawn
    figures["demonstrations_themselves"] = _describe(
        run.environment, resample(run.demos, N_POINTS), codes
    )
    figures["archive_itself"] = _describe(
        run.environment, resample(archive_trajectories, N_POINTS), codes
    )
    return figures, arrays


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


# -- the command -----------------------------------------------------------------------


def run_baselines(
    run_dir: str | Path,
    *,
    out: str | Path | None = None,
    samples: int = 1000,
    vae_iterations: int = 30_000,
    gan_iterations: int = 23_000,
    gan_every: int = 1000,
    seed: int = 0,
) -> Path:
    """Runs the three baselines on the run folder ``run_dir``; returns the output
    folder (default ``RUN/baselines``)."""
    run_dir = Path(run_dir)
    run = load_run(run_dir)
    with RunFolder.open(run_dir):  # no run writes into it meanwhile
        return _run_baselines(
            run,
            run_dir,
            Path(out) if out is not None else run_dir / "baselines",
            samples=samples,
            vae_iterations=vae_iterations,
            gan_iterations=gan_iterations,
            gan_every=gan_every,
            seed=seed,
        )


def _run_baselines(
    run: Run,
    run_dir: Path,
    folder: Path,
    *,
    samples: int,
    vae_iterations: int,
    gan_iterations: int,
    gan_every: int,
    seed: int,
) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    dataset = RunLayout(run_dir).export / "archive-dataset-valid.npz"
    if not dataset.is_file():
        write_dataset(run, dataset, valid_only=True)
    archive_trajectories, _ = load_dataset(dataset)
    if len(archive_trajectories) < 2:
        raise ValueError(
            f"{str(run_dir)!r} has {len(archive_trajectories)} valid elites; the "
            "baselines need at least 2 to train on."
        )

    vae, vae_arrays = vae_generator(
        run, archive_trajectories, samples=samples, iterations=vae_iterations, seed=seed
    )
    gmr, gmr_arrays = gmr_baseline(run, seed=seed)
    gan, history, gan_samples = gan_baseline(
        run,
        archive_trajectories,
        iterations=gan_iterations,
        every=gan_every,
        samples=samples,
        seed=seed,
    )
    figures = {"vae": vae, "gmr": gmr, "gan": gan, "gan_history": history}
    atomic_write_text(folder / "baselines.json", json.dumps(figures, indent=2) + "\n")
    with atomic_path(folder / "vae-samples.npz") as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **vae_arrays)
    with atomic_path(folder / "gmr.npz") as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **gmr_arrays)
    atomic_write_text(folder / "gan-modes.csv", _history_csv(history))
    atomic_write_text(folder / "table.md", _table(figures))
    _plots(run, folder, vae_arrays, gmr_arrays, history, gan_samples)
    return folder


def _fmt(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, dict):
        return ", ".join(f"{k} {v:.0%}" for k, v in value.items())
    if isinstance(value, float):
        return f"{value:.0%}"
    return str(value)


def _table(figures: dict[str, Any]) -> str:
    lines = [
        "# Baselines",
        "",
        "## VAE as a generator (Fig. 7)",
        "",
        "| trained on | trajectories | samples | valid | per mode | distinct codes |",
        "|---|---|---|---|---|---|",
    ]
    vae = figures["vae"]
    for name in ("demonstrations", "archive"):
        row = vae[name]
        lines.append(
            f"| VAE on the {name} | {row['trained_on']} | {row['n']} | "
            f"{_fmt(row['valid_share'])} | {_fmt(row['mode_share'])} | "
            f"{row['distinct_codes']} |"
        )
    for name, label in (
        ("demonstrations_themselves", "the demonstrations"),
        ("archive_itself", "the archive's valid elites"),
    ):
        row = vae[name]
        lines.append(
            f"| ({label}) | | {row['n']} | {_fmt(row['valid_share'])} | "
            f"{_fmt(row['mode_share'])} | {row['distinct_codes']} |"
        )
    lines += [
        "",
        "## GMR (Fig. 11)",
        "",
        "| fitted on | demonstrations | components | predicted path valid | its mode |",
        "|---|---|---|---|---|",
    ]
    for name, row in figures["gmr"].items():
        lines.append(
            f"| {name} | {row['demonstrations']} | {row['components']} | "
            f"{_fmt(row['valid'])} | {_fmt(row['mode'])} |"
        )
    gan = figures["gan"]
    lines += [
        "",
        "## GAN on the archive (Fig. 12)",
        "",
        "| step | valid | per mode | distinct codes |",
        "|---|---|---|---|",
    ]
    for row in figures["gan_history"]:
        lines.append(
            f"| {row['step']} | {_fmt(row['valid_share'])} | "
            f"{_fmt(row['mode_share'])} | {row['distinct_codes']} |"
        )
    archive = gan["archive_itself"]
    lines.append(
        f"| (the archive) | {_fmt(archive['valid_share'])} | "
        f"{_fmt(archive['mode_share'])} | {archive['distinct_codes']} |"
    )
    return "\n".join(lines) + "\n"


def _history_csv(history: list[dict[str, Any]]) -> str:
    modes = sorted({m for row in history for m in (row["mode_share"] or {})})
    header = ["step", "d_loss", "g_loss", "valid_share", "distinct_codes"]
    lines = [",".join(header + [f"share_{m}" for m in modes])]
    for row in history:
        shares = row["mode_share"] or {}
        values = [row[key] for key in header] + [shares.get(m, 0.0) for m in modes]
        lines.append(",".join("" if v is None else str(v) for v in values))
    return "\n".join(lines) + "\n"


def _plots(
    run: Run,
    folder: Path,
    vae: dict[str, np.ndarray],
    gmr: dict[str, np.ndarray],
    history: list[dict[str, Any]],
    gan_samples: np.ndarray,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = run.environment

    def paths(ax: Any, trajectories: np.ndarray, title: str) -> None:
        env.plot_background(ax)
        for trajectory in trajectories[:300]:
            ax.plot(trajectory[:, 0], trajectory[:, 1], lw=0.5, alpha=0.4)
        ax.set_title(title)
        ax.set_aspect("equal")

    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    paths(axes[0], resample(run.demos, N_POINTS), "demonstrations")
    paths(axes[1], vae["demonstrations"], "VAE trained on the demonstrations")
    paths(axes[2], vae["archive"], "VAE trained on the archive")
    with atomic_path(folder / "vae.png") as tmp:
        fig.savefig(tmp, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)

    names = sorted({key.split("/")[0] for key in gmr})
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 5), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        env.plot_background(ax)
        mean, lower, upper = (gmr[f"{name}/{k}"] for k in ("mean", "lower", "upper"))
        ax.fill_between(mean[:, 0], lower[:, 1], upper[:, 1], alpha=0.3)
        ax.plot(mean[:, 0], mean[:, 1], lw=2)
        ax.set_title(f"GMR on {name}")
        ax.set_aspect("equal")
    with atomic_path(folder / "gmr.png") as tmp:
        fig.savefig(tmp, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    modes = sorted({m for row in history for m in (row["mode_share"] or {})})
    steps = [row["step"] for row in history]
    for mode in modes:
        axes[0].plot(
            steps,
            [(row["mode_share"] or {}).get(mode, 0.0) for row in history],
            label=mode,
        )
    axes[0].set_xlabel("training step")
    axes[0].set_ylabel("share of samples")
    axes[0].set_title("GAN samples per mode")
    if modes:
        axes[0].legend()
    paths(axes[1], gan_samples, "GAN samples at the end")
    with atomic_path(folder / "gan.png") as tmp:
        fig.savefig(tmp, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)


def command(argv: list[str]) -> int:
    """``lfbd baselines RUN [options]``; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog="lfbd baselines",
        description="The paper's VAE, GMR and GAN baselines beside a run's archive "
        "(writes RUN/baselines/).",
    )
    parser.add_argument("run_dir", help="a run folder written by `lfbd run`")
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--vae-iterations", type=int, default=30_000)
    parser.add_argument("--gan-iterations", type=int, default=23_000)
    parser.add_argument("--gan-every", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    for name in ("samples", "vae_iterations", "gan_iterations", "gan_every"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1.")
    folder = run_baselines(
        args.run_dir,
        out=args.out,
        samples=args.samples,
        vae_iterations=args.vae_iterations,
        gan_iterations=args.gan_iterations,
        gan_every=args.gan_every,
        seed=args.seed,
    )
    print((folder / "table.md").read_text())
    print(f"Wrote {folder}")
    return 0
