"""[`Run`][lfbd.Run]: a finished (or loaded) run in memory, and reading one back.

`Run` stands above the views: its methods (``plot``, ``figure``, ``analyse``,
``search``, ``export``, ``report``, the notebook display) call down into
`lfbd.views`, which read a run through the `RunLike` protocol and never import `Run`.
[`load_run()`][lfbd.load_run] builds one from the files
[`lfbd.store`][lfbd.store] reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from ribs.archives import ArchiveBase

from lfbd._steps import AnalysisStep, PlotsStep, apply_to_folder
from lfbd.archives._elite_states import EliteStates
from lfbd.config import ExperimentConfig
from lfbd.encoders import Encoder
from lfbd.envs import Environment
from lfbd.store import NotARunFolderError, RunLayout, read_run_parts
from lfbd.trajectories import TrajectoryBatch
from lfbd.views import resimulate

if TYPE_CHECKING:
    from lfbd.evaluators import Evaluator


@dataclass
class Run:
    """A finished (or loaded) run.

    Attributes:
        config: The resolved experiment config.
        environment: The environment, rebuilt from the config's spec.
        encoder: The fitted encoder.
        archive: The ribs archive; elites carry ``valid`` and ``log_likelihood``.
        metrics: One row per iteration (see ``metrics.csv``).
        summary: The figures of ``summary.json``.
        path: The run folder, or None for a run kept in memory only.
        demos: The demonstrations the encoder was fitted on.
        evaluator: Where `valid_trajectories()` re-simulates: while a run's
            post-run steps run, the evaluator its search ran on (its Ray workers,
            say); otherwise None, this process.
        elite_states: The valid elites' states kept by the search that made this
            run (None for a loaded run): `valid_trajectories()` reads them there
            instead of re-simulating.
    """

    config: ExperimentConfig
    environment: Environment
    encoder: Encoder
    archive: ArchiveBase
    metrics: pd.DataFrame
    summary: dict[str, Any]
    path: Path | None = None
    demos: Any = field(default=None, repr=False)
    evaluator: Evaluator | None = field(default=None, repr=False, compare=False)
    elite_states: EliteStates | None = field(default=None, repr=False, compare=False)
    _valid_states: TrajectoryBatch | None = field(default=None, repr=False)
    _figure_png: str | None = field(default=None, repr=False, compare=False)

    def valid_trajectories(self) -> TrajectoryBatch:
        """States of every valid elite, in the order of ``archive.data()``.

        Right after the search, they are the states its own rollouts gave
        (``elite_states``); otherwise the elites are re-simulated on the first call.
        Either way the result is kept, so the analysis and the plots of a run get
        them once.
        """
        if self._valid_states is None:
            data = self.archive.data()
            valid = data["valid"].astype(bool)
            seeds = data.get("rollout_seed")
            solutions = data["solution"][valid]
            kept = (
                self.elite_states.batch(data["index"][valid], seeds[valid])
                if self.elite_states is not None and seeds is not None
                else None
            )
            self.elite_states = None  # read once; the batch below is kept instead
            if kept is not None:
                self._valid_states = kept
            elif self.evaluator is not None and seeds is not None and valid.any():
                self._valid_states = self.evaluator.evaluate(
                    solutions, np.asarray(seeds[valid], dtype=np.uint64)
                ).states
            else:
                self._valid_states = resimulate(
                    self.environment, solutions, None if seeds is None else seeds[valid]
                ).states
        return self._valid_states

    # -- what the commands do, from a notebook -----------------------------------

    def _repr_html_(self) -> str:
        """A summary table and the trajectory figure (Jupyter's rich display). A
        display hook never raises: a figure that cannot be drawn is left out, and
        a summary field of an unexpected type is shown as text or left out."""
        from lfbd.views._notebook import figure_png, run_html

        if self._figure_png is None and len(self.archive):
            try:
                self._figure_png = figure_png(self)
            except Exception:  # the table is still worth showing
                self._figure_png = None
        return run_html(self, self._figure_png)

    def plot(
        self,
        kind: str = "run",
        folder: str | Path | None = None,
        *,
        colour: str | None = None,
        dims: tuple[int, int] = (0, 1),
    ) -> list[Path]:
        """``lfbd plot``: ``lfbd.plot()`` of this run."""
        return plot(self, folder, kind=kind, colour=colour, dims=dims)

    def figure(self, kind: str = "trajectories", **options: Any) -> Any:
        """A matplotlib figure to show inline: ``"trajectories"``
        ([`trajectory_figure()`][lfbd.views.trajectory_figure]) or ``"archive"``
        ([`archive_figure()`][lfbd.views.archive_figure], ``colour`` and
        ``dims`` as options)."""
        if kind == "trajectories":
            from lfbd.views._plots import trajectory_figure

            return trajectory_figure(self, **options)
        if kind == "archive":
            from lfbd.views._archive_views import archive_figure

            return archive_figure(self, **options)
        raise ValueError(f"kind {kind!r} is not 'trajectories' or 'archive'.")

    def analyse(self) -> dict[str, Any]:
        """``lfbd analyse``: ``lfbd.analyse()`` of this run."""
        return analyse(self)

    def search(
        self,
        *,
        likelihood: str | None = None,
        match_demo: np.ndarray | str | Path | None = None,
        constraint: Any = None,
        n: int | None = None,
        distance: str = "encoder",
        valid_only: bool = True,
    ) -> pd.DataFrame:
        """``lfbd search``, in memory: give exactly one of the three queries.

        Args:
            likelihood: ``"most"`` or ``"least"``: the ``n`` (default 10) most or
                least likely elites
                ([`by_likelihood()`][lfbd.views.search.by_likelihood]).
            match_demo: A ``(T, state_dim)`` trajectory or a file holding one: the
                ``n`` (default 5) elites closest to it
                ([`closest_to_demo()`][lfbd.views.search.closest_to_demo]).
            constraint: An environment (name, spec or mapping): the elites still
                valid there ([`by_constraint()`][lfbd.views.search.by_constraint]), the
                ``n`` best or all.
            distance: ``match_demo``: ``"encoder"``, ``"hamming"`` or
                ``"euclidean"``.
            valid_only: ``likelihood`` and ``match_demo``: valid elites only.

        Returns:
            The found elites, one row each (their ``index`` in the archive).
        """
        from lfbd.views import search

        given = [q is not None for q in (likelihood, match_demo, constraint)]
        if sum(given) != 1:
            raise ValueError(
                "Give exactly one of likelihood, match_demo and constraint."
            )
        if likelihood is not None:
            if likelihood not in ("most", "least"):
                raise ValueError(
                    f"likelihood must be 'most' or 'least', got {likelihood!r}."
                )
            return search.by_likelihood(
                self, n=n or 10, most=likelihood == "most", valid_only=valid_only
            )
        if match_demo is not None:
            return search.closest_to_demo(
                self,
                match_demo,
                n=n or 5,
                distance=distance,  # type: ignore[arg-type]  # checked there
                valid_only=valid_only,
            )
        found = search.by_constraint(self, constraint)
        return found if n is None else found.head(n)

    def export(
        self,
        format: str = "npz",
        path: str | Path | None = None,
        *,
        valid_only: bool = False,
    ) -> Path | str:
        """``lfbd export``: the archive as a dataset.

        Args:
            format: ``"npz"`` (returns the file) or ``"minari"`` (returns the
                dataset's id).
            path: The file, or Minari's datasets folder; default in the run
                folder's ``export/``.
        """
        from lfbd.store._layout import RunLayout
        from lfbd.views._export import write_dataset
        from lfbd.views._minari_export import write_minari

        if format not in ("npz", "minari"):
            raise ValueError(f"format must be 'npz' or 'minari', got {format!r}.")
        if path is None:
            if self.path is None:
                raise ValueError("This run has no folder: pass the export's path.")
            layout = RunLayout(self.path)
            path = layout.export_dataset if format == "npz" else layout.export_minari
        if format == "minari":
            return write_minari(self, path, valid_only=valid_only)
        return write_dataset(self, path, valid_only=valid_only)

    def report(self, path: str | Path | None = None) -> Path:
        """``lfbd report``: [`write_report()`][lfbd.views.write_report]."""
        from lfbd.views._report import write_report

        return write_report(self, path)


def load_run(path: str | Path, *, allow_import_targets: bool = False) -> Run:
    """Reads a run folder written by `run()`.

    Nothing in the folder can make Python run code: the config is YAML and must name
    registered plugins, the encoder is JSON plus ``.npz``
    ([`load_encoder()`][lfbd.store.load_encoder]), the archive and demonstrations
    ``.npz`` read with ``allow_pickle=False``.

    Args:
        path: The run folder.
        allow_import_targets: Let its ``config.yaml`` name ``"module:attr"`` import
            targets (only for folders you made yourself).

    Returns:
        A [`Run`][lfbd.Run] whose ``archive`` is a ribs archive with fields ``valid``
        and ``log_likelihood``, ``encoder`` the fitted encoder and ``environment``
        rebuilt from the config.

    Raises:
        lfbd.store.NotARunFolderError: ``path`` does not exist or is not a run
            folder (a `FileNotFoundError`).
        lfbd.store.RunFolderError: A file of the folder is damaged (truncated,
            empty or of another kind), or the folder comes from an lfbd that pickled
            its encoder; the message names the file.
        lfbd.config.ConfigError: ``config.yaml`` is not a valid config.
    """
    path = Path(path)
    return Run(
        **read_run_parts(path, allow_import_targets=allow_import_targets), path=path
    )


def _loaded(run: Run | str | Path, allow_import_targets: bool) -> Run:
    if isinstance(run, Run):
        return run
    return load_run(run, allow_import_targets=allow_import_targets)


def analyse(
    run: Run | str | Path, *, allow_import_targets: bool = False
) -> dict[str, Any]:
    """What ``lfbd analyse`` does (``lfbd.analyse`` at the top level): the
    [`AnalysisStep`][lfbd._steps.AnalysisStep], written into the run's folder when
    it has one.

    Args:
        run: A run, or the path of its folder.
        allow_import_targets: Let the folder's config name ``"module:attr"`` import
            targets (folders you made yourself only).

    Returns:
        The analysis (see [`lfbd.views.analyse()`][lfbd.views.analyse]).
    """
    run = _loaded(run, allow_import_targets)
    step = AnalysisStep()
    if run.path is None:
        step.apply(run)
    else:
        apply_to_folder(step, run)
    return run.summary["analysis"]


#: What ``lfbd plot --kind`` draws.
PLOT_KINDS = ("run", "archive", "growth")


def plot(
    run: Run | str | Path,
    folder: str | Path | None = None,
    *,
    kind: str = "run",
    colour: str | None = None,
    dims: tuple[int, int] = (0, 1),
    allow_import_targets: bool = False,
) -> list[Path]:
    """What ``lfbd plot`` does (``lfbd.plot`` at the top level): a run's plots.

    Args:
        run: A run, or the path of its folder; for ``kind="growth"`` also a sweep's
            folder (``lfbd ablate``'s).
        folder: Where to draw them; default the run's (or sweep's) own folder. The
            run's plots drawn there are recorded as done in its ``summary.json``.
        kind: ``"run"``: the trajectories and the archive's growth (what
            ``lfbd run`` draws); ``"archive"``: the archive itself
            ([`archive_figure()`][lfbd.views.archive_figure], into
            ``archive.png``); ``"growth"``: elites, valid elites and QD score against
            evaluations, every run of a sweep on one figure
            (``archive_growth.png``).
        colour: ``kind="archive"``: colour the elites of every panel by
            ``objective``, ``valid``, ``log_likelihood`` or ``mode``; None: the
            heatmap by objective, the code-distance panel by mode where the
            environment labels modes.
        dims: ``kind="archive"``: the two measure dimensions of a grid or CVT
            archive's heatmap.
        allow_import_targets: Let the folder's config name ``"module:attr"`` import
            targets (folders you made yourself only).

    Returns:
        The paths written.

    Raises:
        ValueError: An unknown ``kind`` or ``colour``, or bad ``dims``.
    """
    if kind not in PLOT_KINDS:
        raise ValueError(f"kind {kind!r} is not one of {', '.join(PLOT_KINDS)}.")
    if kind == "growth" and not isinstance(run, Run):
        from lfbd.views._archive_views import plot_growth, sweep_metrics

        metrics = sweep_metrics(run)
        if not metrics:
            raise NotARunFolderError(
                f"{str(run)!r} holds no run with a metrics.csv (neither a run folder "
                "nor a sweep folder with runs/<cell>/seed<n>)."
            )
        out = Path(folder if folder is not None else run)
        return [plot_growth(metrics, RunLayout(out).archive_growth_plot)]
    run = _loaded(run, allow_import_targets)
    if kind in ("archive", "growth"):
        from lfbd.views._archive_views import plot_archive
        from lfbd.views._plots import plot_archive_growth

        into = folder if folder is not None else run.path
        if into is None:
            raise ValueError("This run has no folder: pass `folder` to draw into.")
        layout = RunLayout(into)
        if kind == "growth":
            return [plot_archive_growth(run, layout.archive_growth_plot)]
        return [plot_archive(run, layout.archive_plot, colour=colour, dims=dims)]

    from lfbd.views._plots import plot_run

    if folder is not None:
        return plot_run(run, folder)
    return apply_to_folder(PlotsStep(), run)
