"""PNG plots of a run: trajectories and control points coloured by likelihood
(Fig. 6), and archive growth."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

from lfbd.utils._matplotlib_backend import backend, plain_text

matplotlib.use(backend())
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection

from lfbd.store._layout import RunLayout
from lfbd.utils._atomic import save_figure
from lfbd.views._run_like import RunLike, resimulate

if TYPE_CHECKING:
    from lfbd.envs import Environment
    from lfbd.trajectories import TrajectoryBatch

#: At most this many elite trajectories are drawn (a seeded random subset). Beyond
#: about 2000 thin lines the panel saturates (the modes no longer show apart) while
#: drawing and encoding the PNG grow with the number (the planning figure: 2.1 s
#: with 4000, 1.3 s with 2000, on a slow day of the 2-core machine).
MAX_TRAJECTORIES = 2000


#: The colour map of likelihood in every figure (and the report): more likely is
#: brighter (yellow), less likely darker (purple).
LIKELIHOOD_CMAP = "viridis"


def label_state_axes(ax, environment: Environment) -> None:
    """Names ``ax``'s axes after the environment's first two state coordinates
    (``Environment.state_label``)."""
    ax.set_xlabel(plain_text(environment.state_label(0)))
    ax.set_ylabel(plain_text(environment.state_label(1)))


def _elite_subset(run: RunLike, valid_only: bool) -> tuple[dict[str, np.ndarray], list]:
    """A seeded subset of (valid) elites, least likely first, and their states."""
    data = run.archive.data()
    valid = data["valid"].astype(bool)
    keep = valid if valid_only else np.ones(len(valid), bool)
    chosen = np.flatnonzero(keep)
    if len(chosen) > MAX_TRAJECTORIES:
        rng = np.random.default_rng(0)
        chosen = np.sort(rng.choice(chosen, MAX_TRAJECTORIES, replace=False))
    # Least likely first, so that the likely ones are drawn on top.
    chosen = chosen[np.argsort(data["log_likelihood"][chosen], kind="stable")]
    elites = {name: arr[chosen] for name, arr in data.items()}
    if valid_only:  # reuse the run's (cached) re-simulation of its valid elites
        cached = run.valid_trajectories()
        positions = np.searchsorted(np.flatnonzero(valid), chosen)
        return elites, [cached[int(i)] for i in positions]
    seeds = elites.get("rollout_seed")
    return elites, list(resimulate(run.environment, elites["solution"], seeds).states)


def plot_trajectories(
    run: RunLike, path: str | Path, *, valid_only: bool = True
) -> Path:
    """Writes [`trajectory_figure()`][lfbd.views.trajectory_figure] to ``path``
    (PNG)."""
    path = Path(path)
    save_figure(trajectory_figure(run, valid_only=valid_only), path)
    return path


def trajectory_figure(run: RunLike, *, valid_only: bool = True) -> plt.Figure:
    """Demonstrations, elite trajectories coloured by likelihood and, when the
    environment's ``control_points`` hook gives any, the control points sized by
    likelihood (the paper's Fig. 6). The first two state dimensions are drawn.
    """
    elites, elite_states = _elite_subset(run, valid_only)
    env = run.environment
    control = env.control_points(elites["solution"])
    has_points = control is not None
    n_panels = 3 if has_points else 2
    fig, axes = plt.subplots(1, n_panels, figsize=(5.2 * n_panels, 4.8))
    demos = run.demos if run.demos is not None else env.demos()

    ax = axes[0]
    env.plot_background(ax)
    ax.add_collection(LineCollection([d[:, :2] for d in demos], colors="k", lw=0.8))
    drawn = _draw_mixture(ax, run.encoder)
    ax.set_title(
        f"A. {len(demos)} demonstrations"
        + (f", {drawn} mixture components" if drawn else "")
    )

    ax = axes[1]
    env.plot_background(ax)
    likelihood = elites["log_likelihood"]
    norm = plt.Normalize(
        *(np.percentile(likelihood, [1, 100]) if len(likelihood) else (0, 1))
    )
    if len(likelihood):
        lines = LineCollection(
            [s[:, :2] for s in elite_states],
            array=likelihood,
            cmap=LIKELIHOOD_CMAP,
            norm=norm,
            lw=0.5,
            alpha=0.8,
        )
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, label=run.encoder.score_label)
    data = run.archive.data("valid")
    n_pool = int(np.count_nonzero(data)) if valid_only else len(data)
    pool = f"{n_pool} valid elites" if valid_only else f"{n_pool} elites"
    shown = (
        f"all {pool}"
        if len(likelihood) == n_pool
        else f"{len(likelihood)} of {pool} (random subset)"
    )
    ax.set_title(f"B. {shown}")

    if has_points:
        ax = axes[2]
        env.plot_background(ax)
        if len(likelihood) and control is not None:
            points = control
            low, high = float(norm.vmin or 0.0), float(norm.vmax or 0.0)
            relative = (likelihood - low) / max(high - low, 1e-12)
            sizes = 2 + 30 * np.clip(relative, 0, 1) ** 2
            scatter = ax.scatter(
                points[..., 0].ravel(),
                points[..., 1].ravel(),
                c=np.repeat(likelihood, points.shape[1]),
                s=np.repeat(sizes, points.shape[1]),
                cmap=LIKELIHOOD_CMAP,
                norm=norm,
                alpha=0.6,
                linewidths=0,
            )
            fig.colorbar(scatter, ax=ax, label=run.encoder.score_label)
            _size_legend(ax, low, high, lambda r: 2 + 30 * r**2)
        ax.set_title("C. control points, sized by likelihood")
        # Control points lie in state coordinates: the trajectories' frame, widened
        # to hold every point (unless the background fixed the limits).
        ax.update_datalim(np.array([axes[1].get_xlim(), axes[1].get_ylim()]).T)
        ax.autoscale_view()

    for ax in axes:
        label_state_axes(ax, env)
    fig.suptitle(plain_text(run.config.name))
    fig.tight_layout()
    return fig


def _size_legend(ax, low: float, high: float, size) -> None:
    """A legend of marker sizes for three likelihoods from ``low`` to ``high``
    (``size`` maps a relative likelihood in [0, 1] to a marker area)."""
    handles = [
        ax.scatter([], [], s=size(r), color="0.35", linewidths=0)
        for r in (0.0, 0.5, 1.0)
    ]
    labels = [f"{low + r * (high - low):.1f}" for r in (0.0, 0.5, 1.0)]
    ax.legend(
        handles,
        labels,
        title="likelihood",
        loc="lower left",
        fontsize=7,
        title_fontsize=7,
        framealpha=0.85,
    )


def _draw_mixture(ax, encoder) -> int:
    """Draws the 2-sigma ellipse of every state region of the encoder
    (``Encoder.state_regions``: a mixture's components, the paper's Fig. 14) in
    the first two state dimensions; returns how many were drawn."""
    from matplotlib.patches import Ellipse

    regions = encoder.state_regions()
    if regions is None:
        return 0
    means, covariances = regions[0][:, :2], regions[1][:, :2, :2]
    for mean, covariance in zip(means, covariances, strict=True):
        variances, axes = np.linalg.eigh(covariance)
        angle = np.degrees(np.arctan2(axes[1, 1], axes[0, 1]))
        width, height = 4.0 * np.sqrt(np.maximum(variances[::-1], 0.0))
        ax.add_patch(
            Ellipse(
                mean,
                width,
                height,
                angle=angle,
                fill=False,
                ec="tab:orange",
                lw=1.2,
                zorder=5,
            )
        )
    ax.plot(means[:, 0], means[:, 1], "+", color="tab:orange", ms=5, zorder=5)
    return len(means)


def plot_transfer(
    run: RunLike,
    environment: Environment,
    trajectories: Sequence[np.ndarray],
    path: str | Path,
    *,
    title: str = "",
) -> Path:
    """The run's valid elites in its own environment beside those valid in another
    (the paper's Fig. 16: trained on the toy, re-simulated on the arm).

    Args:
        run: The run (left: its valid elites, re-simulated in its environment).
        environment: The other environment (right: its ``plot_background``).
        trajectories: The elites' state trajectories valid there.
    """
    path = Path(path)
    here = run.valid_trajectories()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    panels = (
        (axes[0], run.environment, here, f"A. {len(here)} valid in the run's own"),
        (axes[1], environment, trajectories, f"B. {len(trajectories)} valid there"),
    )
    alpha = float(np.clip(200 / max(len(here), 1), 0.05, 0.8))  # dense: lighter
    for ax, env, states, label in panels:
        env.plot_background(ax)
        lines = [s[:, :2] for s in states]
        ax.add_collection(LineCollection(lines, colors="tab:blue", lw=0.4, alpha=alpha))
        ax.set_aspect("equal")
        ax.set_title(label)
        label_state_axes(ax, env)
    fig.suptitle(plain_text(title or run.config.name))
    fig.tight_layout()
    save_figure(fig, path)
    return path


def plot_archive_growth(run: RunLike, path: str | Path) -> Path:
    """Elites, valid elites and QD score against evaluations
    (`growth_figure()` of one run)."""
    from lfbd.views._archive_views import plot_growth

    name = run.config.name
    return plot_growth({name: run.metrics}, path, title=f"{name}: archive growth")


def plot_search(
    environment: Environment,
    trajectories: Sequence[np.ndarray] | TrajectoryBatch,
    path: str | Path,
    *,
    values: np.ndarray | None = None,
    value_label: str = "",
    cmap: str = "plasma",
    query: np.ndarray | None = None,
    title: str = "",
) -> Path:
    """Found trajectories over the environment's map (Fig. 10), the query on top.

    Args:
        environment: Draws the scene (``plot_background``) and names the axes.
        trajectories: The found trajectories, best first (drawn last, on top).
        values: ``(n,)`` colour values (e.g. distances), or None for one colour.
        value_label: The colour bar's label.
        cmap: The colour map of ``values``: `LIKELIHOOD_CMAP` for likelihoods (as
            every figure), otherwise one whose bright end is the ranking's best
            (``"plasma"`` when higher is better, ``"plasma_r"`` when lower is).
        query: A ``(T, d)`` query demonstration drawn in black, or None.
        title: The figure's title: what was searched and how it is ranked.
    """
    path = Path(path)
    fig, ax = plt.subplots(figsize=(6.5, 5))
    environment.plot_background(ax)
    # Given best first, drawn best last: on top of the thousands below it.
    segments = [t[:, :2] for t in trajectories][::-1]
    many = len(segments) > 300
    width, alpha = (0.4, 0.35) if many else (1.0, 0.8)
    if values is not None and len(segments):
        lines = LineCollection(
            segments,
            array=np.asarray(values)[::-1],
            cmap=cmap,
            lw=width,
            alpha=alpha,
        )
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, label=value_label)
    else:
        ax.add_collection(
            LineCollection(segments, colors="tab:blue", lw=width * 0.6, alpha=alpha)
        )
    if query is not None:
        ax.plot(query[:, 0], query[:, 1], "k--", lw=2.0, label="query", zorder=5)
        ax.legend(loc="upper right")
    label_state_axes(ax, environment)
    shown = f"{title}\n(best drawn on top)" if many and title else title
    ax.set_title(plain_text(shown), fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)
    return path


def plot_run(run: RunLike, folder: str | Path) -> list[Path]:
    """Writes every plot of a run into ``folder`` and returns the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return [
        plot_trajectories(run, RunLayout(folder).trajectories_plot),
        plot_archive_growth(run, RunLayout(folder).archive_growth_plot),
    ]
