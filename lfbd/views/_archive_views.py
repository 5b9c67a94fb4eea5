"""Views of a run's archive itself, not of its trajectories.

- [`archive_figure()`][lfbd.views.archive_figure]: for a grid or CVT archive,
  ``ribs.visualize``'s heatmap over two measure dimensions; for discrete codes (the
  mixture encoders' top-m codes), the occupancy of each code position by each value
  (component × rank); for every encoder, the elites embedded in the plane by their
  code distance (``Encoder.distance``, t-SNE). Heatmap and embedding are
  coloured by ``objective``, ``valid``, ``log_likelihood`` or ``mode`` (the way
  each elite solves the task, where the environment labels modes: its elites are
  re-simulated to tell). By default the heatmap shows the objective and the
  embedding the modes where the environment labels them (do they separate?), else
  the objective.
- `growth_figure()`: elites, valid elites
  and QD score against evaluations for several runs (a sweep's) on one figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import matplotlib

from lfbd.utils._matplotlib_backend import backend, plain_text

matplotlib.use(backend())
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np
import pandas as pd
from ribs.archives import ArchiveBase, CVTArchive, GridArchive

from lfbd.measure_space import MeasureSpace
from lfbd.store._layout import RunLayout
from lfbd.utils._atomic import save_figure
from lfbd.views._run_like import RunLike

ColourField = Literal["objective", "valid", "log_likelihood", "mode"]
#: What the heatmap and the embedding can be coloured by: fields every elite has,
#: and ``mode`` (``Environment.modes`` of the re-simulated elites).
COLOUR_FIELDS: tuple[str, ...] = ("objective", "valid", "log_likelihood", "mode")

#: One colour per mode, in the order of the modes' sorted labels (matplotlib's tab10).
_MODE_COLOURS = [f"C{i}" for i in range(10)]

#: At most this many elites are embedded (a seeded random subset): the distance
#: matrix is quadratic in their number (t-SNE of 600: about 3 s).
MAX_EMBEDDED = 600

#: Cells per chosen dimension when a CVT archive is projected on two dimensions.
PROJECTION_BINS = 40


def code_occupancy(codes: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """How many elites hold each value at each code position.

    Args:
        codes: ``(n, d_z)`` integer-valued codes.
        low: ``(d_z,)`` smallest value of each position.
        high: ``(d_z,)`` largest value.

    Returns:
        ``(n_values, d_z)`` counts; row ``v`` is the value ``min(low) + v`` (for a
        top-m code: component ``v - 1``, row 0 the sentinel "no component").
    """
    first, last = int(np.min(low)), int(np.max(high))
    values = np.rint(codes).astype(np.int64) - first
    counts = np.zeros((last - first + 1, codes.shape[1]), dtype=np.int64)
    for position in range(codes.shape[1]):
        counts[:, position] = np.bincount(values[:, position], minlength=len(counts))
    return counts


def code_embedding(run: RunLike, indices: np.ndarray) -> np.ndarray:
    """``(len(indices), 2)`` planar positions of the chosen elites, near each other
    when their codes are (``run.encoder.distance``).

    The embedding is t-SNE on the precomputed distances, seeded (the same elites
    give the same picture). Not metric MDS: the mixture codes' Bhattacharyya
    distances span seven orders of magnitude (1 % of pairs of a planning run lie
    100× beyond the median), and MDS then spends the plane on a few outliers.
    """
    from sklearn.manifold import TSNE

    codes = run.archive.data("measures")[indices]
    if len(codes) < 5:
        return np.zeros((len(codes), 2))
    distances = run.encoder.distance(codes[:, None, :], codes[None, :, :])
    distances = 0.5 * (distances + distances.T)  # exactly symmetric
    tsne = TSNE(
        metric="precomputed",
        init="random",
        perplexity=min(30.0, (len(codes) - 1) / 3),
        random_state=0,
    )
    return tsne.fit_transform(distances)


def elite_modes(run: RunLike, positions: np.ndarray | None = None) -> np.ndarray | None:
    """``(n,)`` mode labels of the elites at ``positions`` of ``archive.data()``
    (all by default), re-simulated with their rollout seeds; None when the
    environment labels no modes."""
    from lfbd.views._run_like import resimulate

    data = run.archive.data()
    chosen = np.arange(len(data["index"])) if positions is None else positions
    seeds = data.get("rollout_seed")
    if not len(chosen):
        return None
    rollouts = resimulate(
        run.environment,
        data["solution"][chosen],
        None if seeds is None else seeds[chosen],
    )
    modes = run.environment.modes(rollouts.states)
    return None if modes is None else np.asarray(modes, dtype=str)


class _Colouring:
    """What colours the elites of one panel: ``(n,)`` numbers, or mode labels.

    Attributes:
        values: ``(n,)`` floats, one per elite at ``positions`` of
            ``archive.data()`` (all elites when None); for modes, each elite's
            position in ``names``.
        label: The colour bar's (or legend's) title.
        names: The mode labels, sorted, or None for a numeric field.
    """

    def __init__(
        self,
        run: RunLike,
        data: Mapping[str, np.ndarray],
        colour: str,
        positions: np.ndarray | None = None,
        modes: np.ndarray | None = None,
    ):
        if colour not in COLOUR_FIELDS:
            raise ValueError(
                f"colour {colour!r} is not an elite field to colour by; choose one "
                f"of {', '.join(COLOUR_FIELDS)}."
            )
        self.names: list[str] | None = None
        if colour == "mode":
            if modes is None:
                modes = elite_modes(run, positions)
            if modes is None:
                name = run.config.environment.name
                raise ValueError(
                    f"colour 'mode': environment {name!r} labels no modes; colour "
                    "by objective, valid or log_likelihood."
                )
            self.names = sorted(set(modes.tolist()))
            self.values = np.searchsorted(self.names, modes).astype(np.float64)
            self.label = "mode"
        else:
            values = np.asarray(data[colour], dtype=np.float64)
            self.values = values if positions is None else values[positions]
            self.label = {
                "valid": "valid (1) / not (0)",
                "log_likelihood": run.encoder.score_label,
            }.get(colour, "objective")
        self.colour = colour

    def cmap(self) -> Any:
        if self.names is not None:
            return matplotlib.colors.ListedColormap(
                _MODE_COLOURS[: max(len(self.names), 1)]
            )
        return "coolwarm_r" if self.colour == "valid" else None


def _heatmap(
    ax: plt.Axes, run: RunLike, colouring: _Colouring, dims: tuple[int, int]
) -> None:
    """``ribs.visualize``'s heatmap of a grid or CVT archive over ``dims``; an
    archive of more than two dimensions is first projected: each cell of the two
    chosen dimensions shows its best elite (by the colour's value; by objective
    for modes)."""
    from ribs.visualize import cvt_archive_heatmap, grid_archive_heatmap

    archive: Any = run.archive  # a GridArchive or a CVTArchive
    values = colouring.values
    kwargs: dict[str, Any] = {
        "cmap": colouring.cmap() or "magma",
        "cbar_kwargs": {"label": colouring.label},
    }
    if colouring.names is not None:  # one colour per mode, named on the colour bar
        kwargs.update(vmin=-0.5, vmax=len(colouring.names) - 0.5)
        kwargs["cbar_kwargs"].update(
            ticks=list(range(len(colouring.names))),
            format=matplotlib.ticker.FixedFormatter(colouring.names),
        )
    if archive.measure_dim == 1 or (archive.measure_dim == 2 and dims == (0, 1)):
        frame = pd.DataFrame({"index": archive.data("index"), "objective": values})
        if isinstance(archive, GridArchive):
            grid_archive_heatmap(archive, ax, df=frame, **kwargs)
        else:
            cvt_archive_heatmap(archive, ax, df=frame, **kwargs)
        return
    space = run.encoder.measure_space
    low, high = archive.lower_bounds[list(dims)], archive.upper_bounds[list(dims)]
    if isinstance(archive, GridArchive):
        bins = [int(archive.dims[d]) for d in dims]
    elif space.discrete:  # a CVT archive over integer codes: a cell per value
        bins = [int(space.values_per_dim[d]) for d in dims]
        low, high = space.low[list(dims)] - 0.5, space.high[list(dims)] + 0.5
    else:
        bins = [PROJECTION_BINS, PROJECTION_BINS]
    projected = GridArchive(
        solution_dim=1,
        dims=bins,
        ranges=list(zip(low.tolist(), high.tolist(), strict=True)),
    )
    measures = archive.data("measures")[:, list(dims)]
    # Each cell keeps its best elite by ``rank``; it shows the elite's colour value.
    rank = values if colouring.names is None else archive.data("objective")
    projected.add(values[:, None], rank, measures)
    shown = projected.data(return_type="pandas")
    shown["objective"] = shown["solution_0"]
    grid_archive_heatmap(projected, ax, df=shown, **kwargs)
    ax.set_title(f"best elite of each cell of dimensions {dims[0]}, {dims[1]}")


def _occupancy_panel(
    fig: plt.Figure, ax: plt.Axes, measures: np.ndarray, space: MeasureSpace
) -> None:
    """How many of the ``(n, m)`` discrete codes hold each value at each position,
    on a log scale of the counts' own range."""
    counts = code_occupancy(measures, space.low, space.high)
    first = int(np.min(space.low))
    shown = np.ma.masked_equal(counts, 0)
    mesh = ax.pcolormesh(
        np.arange(counts.shape[1] + 1) - 0.5,
        np.arange(len(counts) + 1) - 0.5 + first,
        shown,
        cmap="viridis",
        norm=matplotlib.colors.LogNorm(
            vmin=max(int(shown.min() or 1), 1),
            vmax=max(int(shown.max() or 1), int(shown.min() or 1) + 1),
        ),
    )
    fig.colorbar(mesh, ax=ax, label="elites")
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_xlabel("code position (rank)")
    ax.set_ylabel("value (component; -1: none)")


def embedded_elites(count: int) -> np.ndarray:
    """The positions of the ``count`` elites that the embedding places: all, or
    a seeded subset of `MAX_EMBEDDED`."""
    chosen = np.arange(count)
    if count > MAX_EMBEDDED:
        rng = np.random.default_rng(0)
        chosen = np.sort(rng.choice(chosen, MAX_EMBEDDED, replace=False))
    return chosen


def _embedding_panel(
    fig: plt.Figure,
    ax: plt.Axes,
    run: RunLike,
    chosen: np.ndarray,
    colouring: _Colouring,
) -> int:
    """The elites at positions ``chosen`` (`embedded_elites()`) placed by code
    distance, coloured by ``colouring`` (of the same elites); returns how many
    are drawn."""
    values = colouring.values
    points = code_embedding(run, chosen)
    if colouring.names is not None:
        colours = _MODE_COLOURS
        for code, name in enumerate(colouring.names):
            here = values == code
            ax.scatter(
                points[here, 0],
                points[here, 1],
                color=colours[code % len(colours)],
                s=9,
                linewidths=0,
                label=f"{plain_text(name)} ({int(here.sum())})",
            )
        ax.legend(title="mode", fontsize=8, title_fontsize=8, markerscale=2)
    else:
        order = np.argsort(values, kind="stable")  # high on top
        scatter = ax.scatter(
            points[order, 0],
            points[order, 1],
            c=values[order],
            cmap=colouring.cmap() or "viridis",
            s=9,
            linewidths=0,
        )
        fig.colorbar(scatter, ax=ax, label=colouring.label)
    ax.set_xlabel("t-SNE 1 (near: similar codes)")
    ax.set_ylabel("t-SNE 2")
    ax.set_xticks([])
    ax.set_yticks([])
    return len(chosen)


def archive_figure(
    run: RunLike, *, colour: str | None = None, dims: Sequence[int] = (0, 1)
) -> plt.Figure:
    """The run's archive in up to three panels (see the module docstring).

    Args:
        run: The run.
        colour: ``objective``, ``valid``, ``log_likelihood`` or ``mode``, for every
            panel; None (the default): the heatmap by objective, the embedding by
            mode where the environment labels modes, else by objective.
        dims: The two measure dimensions of the heatmap (grid and CVT archives).

    Raises:
        ValueError: An unknown ``colour``, ``mode`` for an environment without
            modes, or ``dims`` not two distinct dimensions of the archive's
            measures.
    """
    archive: ArchiveBase = run.archive
    dims = tuple(int(d) for d in dims)
    if archive.measure_dim > 1 and (  # a 1-D archive has one heatmap only
        len(dims) != 2
        or dims[0] == dims[1]
        or not all(0 <= d < archive.measure_dim for d in dims)
    ):
        last = archive.measure_dim - 1
        raise ValueError(
            f"dims must be two distinct measure dimensions in 0..{last}, got "
            f"{list(dims)}."
        )
    data = archive.data()
    panels = ["heatmap"] if isinstance(archive, GridArchive | CVTArchive) else []
    colouring = _Colouring(run, data, colour or "objective") if panels else None
    embedded = embedded_elites(len(data["index"]))
    if colour is None:  # the modes where the environment labels them
        modes = elite_modes(run, embedded)
        embedding_colouring = _Colouring(
            run, data, "objective" if modes is None else "mode", embedded, modes
        )
    else:
        embedding_colouring = _Colouring(run, data, colour, embedded)
    space = run.encoder.measure_space
    panels += ["occupancy"] if space.discrete else []
    panels += ["embedding"]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.4 * len(panels), 4.6))
    axes = np.atleast_1d(axes)
    letters = iter("ABC")
    for ax, panel in zip(axes, panels, strict=True):
        title = f"{next(letters)}. "
        if panel == "heatmap":
            assert colouring is not None
            _heatmap(ax, run, colouring, (dims[0], dims[1]))
            ax.set_title(title + (ax.get_title() or "the archive"))
            ax.set_xlabel(f"measure {dims[0]}")
            ax.set_ylabel(f"measure {dims[1]}")
        elif panel == "occupancy":
            _occupancy_panel(fig, ax, data["measures"], space)
            ax.set_title(f"{title}code occupancy, {len(data['index'])} elites")
        else:
            shown = _embedding_panel(fig, ax, run, embedded, embedding_colouring)
            ax.set_title(f"{title}{shown} elites placed by code distance")
    kind = type(archive).__name__
    fig.suptitle(plain_text(f"{run.config.name}: archive ({kind})"))
    fig.tight_layout()
    return fig


def plot_archive(
    run: RunLike,
    path: str | Path,
    *,
    colour: str | None = None,
    dims: Sequence[int] = (0, 1),
) -> Path:
    """Writes [`archive_figure()`][lfbd.views.archive_figure] to ``path``."""
    return save_figure(archive_figure(run, colour=colour, dims=dims), Path(path))


def growth_figure(metrics: Mapping[str, pd.DataFrame], title: str = "") -> plt.Figure:
    """Elites, valid elites and QD score against evaluations, one line per run.

    Args:
        metrics: Run label -> its ``metrics.csv`` (columns ``evaluations``,
            ``archive_size``, ``valid_elites``, ``qd_score``).
        title: The figure's title.
    """
    columns = (
        ("archive_size", "elites"),
        ("valid_elites", "valid elites"),
        ("qd_score", "QD score"),
    )
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    # A sweep's runs "<cell>/seed<n>": one colour per cell, one line style per seed.
    cells = list(dict.fromkeys(label.split("/")[0] for label in metrics))
    colours = plt.get_cmap("tab10" if len(cells) <= 10 else "tab20")
    styles = ("-", "--", ":", "-.")
    seen: dict[str, int] = {}
    for label, frame in metrics.items():
        cell = label.split("/")[0]
        style = styles[seen.get(cell, 0) % len(styles)]
        seen[cell] = seen.get(cell, 0) + 1
        for ax, (column, _) in zip(axes, columns, strict=True):
            if column in frame and len(frame):
                ax.plot(
                    frame["evaluations"],
                    frame[column],
                    color=colours(cells.index(cell) % colours.N),
                    ls=style,
                    lw=1.2,
                    label=plain_text(label),
                )
    for ax, (_, name) in zip(axes, columns, strict=True):
        ax.set_xlabel("evaluations")
        ax.set_title(plain_text(name))
        ax.grid(alpha=0.3)
    if axes[0].get_lines():
        axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(plain_text(title or f"archive growth of {len(metrics)} runs"))
    fig.tight_layout()
    return fig


def sweep_metrics(folder: str | Path) -> dict[str, pd.DataFrame]:
    """Every run's ``metrics.csv`` under a folder, by run label.

    Args:
        folder: A sweep's folder (its runs in ``runs/<cell>/seed<n>``, as
            ``lfbd ablate`` writes them) or one run folder.

    Returns:
        ``"<cell>/seed<n>"`` (or the run folder's name) -> its metrics, in sorted
        order; runs without metrics yet are left out.

    Raises:
        lfbd.store.RunFolderError: A ``metrics.csv`` is damaged.
    """
    from lfbd.store._run_folder import read_metrics

    folder = Path(folder)
    if (folder / RunLayout.METRICS).is_file():
        return {folder.name: read_metrics(folder)}
    runs = sorted(p.parent for p in folder.glob(f"runs/*/*/{RunLayout.METRICS}"))
    return {f"{run.parent.name}/{run.name}": read_metrics(run) for run in runs}


def plot_growth(
    metrics: Mapping[str, pd.DataFrame], path: str | Path, title: str = ""
) -> Path:
    """Writes `growth_figure()` to
    ``path``."""
    return save_figure(growth_figure(metrics, title), Path(path))
