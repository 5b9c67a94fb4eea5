"""``lfbd baselines RUN``: the VAE, GMR and GAN baselines
([`lfbd_vae.baselines`][lfbd_vae.baselines]) beside a run's archive.

Writes ``RUN/baselines/``: ``table.md``, ``baselines.json`` (every figure),
``vae-samples.npz``, ``gmr.npz``, ``gan-modes.csv`` and the figures ``vae.png``,
``gmr.png``, ``gan.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from lfbd import Run, load_run
from lfbd.store import RunFolder, RunLayout
from lfbd.trajectories import resample
from lfbd.utils import atomic_path, atomic_write_text, make_folder
from lfbd.views import dataset_is_current, load_dataset, write_dataset
from lfbd_vae.baselines import N_POINTS, gan_baseline, gmr_baseline, vae_generator

__all__ = ["command", "run_baselines"]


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
    make_folder(folder)
    dataset = RunLayout(run_dir).export / "archive-dataset-valid.npz"
    if not dataset_is_current(dataset, run, valid_only=True):  # stale: rewritten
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

    from lfbd.utils import backend

    matplotlib.use(backend())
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
