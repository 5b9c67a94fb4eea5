"""A run's results in memory: [`Run`][lfbd.Run], the elite schema, re-simulation.

This module sits below the search loop and the run folder: the loop stores
`EXTRA_FIELDS` with every elite, the run folder writes and reads a `Run`, and the
analysis, plots, search and export take one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from ribs.archives import ArchiveBase

from lfbd.config import ExperimentConfig
from lfbd.encoders import Encoder
from lfbd.envs import Environment, Rollouts
from lfbd.trajectories import TrajectoryBatch

if TYPE_CHECKING:
    from lfbd.evaluators import Evaluator

__all__ = ["EXTRA_FIELDS", "Run", "resimulate"]

#: Fields every elite stores besides solution, objective and measures:
#: ``rollout_seed`` is the seed its rollout ran with, so that re-simulating an elite
#: of a stochastic environment gives back the trajectory that was encoded.
EXTRA_FIELDS: dict[str, tuple[tuple[int, ...], Any]] = {
    "valid": ((), np.bool_),
    "log_likelihood": ((), np.float64),
    "rollout_seed": ((), np.uint64),
}


def resimulate(
    environment: Environment, solutions: np.ndarray, seeds: np.ndarray | None
) -> Rollouts:
    """Rolls out ``(n, param_dim)`` elites again with their ``(n,)`` rollout seeds
    (None for archives from before elites kept them: unseeded)."""
    if seeds is not None:
        seeds = np.asarray(seeds, dtype=np.uint64)
    return environment.evaluate(solutions, seeds)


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
    _valid_states: TrajectoryBatch | None = field(default=None, repr=False)
    _figure_png: str | None = field(default=None, repr=False, compare=False)

    def valid_trajectories(self) -> TrajectoryBatch:
        """States of every valid elite, in the order of ``archive.data()``.

        The elites are re-simulated on the first call and the result is kept, so the
        analysis and the plots of a run simulate them once.
        """
        if self._valid_states is None:
            data = self.archive.data()
            valid = data["valid"].astype(bool)
            seeds = data.get("rollout_seed")
            solutions = data["solution"][valid]
            if self.evaluator is not None and seeds is not None and valid.any():
                rollouts = self.evaluator.evaluate(
                    solutions, np.asarray(seeds[valid], dtype=np.uint64)
                )
            else:
                rollouts = resimulate(
                    self.environment, solutions, None if seeds is None else seeds[valid]
                )
            self._valid_states = rollouts.states
        return self._valid_states

    # -- what the commands do, from a notebook -----------------------------------

    def _repr_html_(self) -> str:
        """A summary table and the trajectory figure (Jupyter's rich display)."""
        from lfbd.notebook import run_html

        return run_html(self)

    def plot(
        self,
        kind: str = "run",
        folder: str | Path | None = None,
        *,
        colour: str = "objective",
        dims: tuple[int, int] = (0, 1),
    ) -> list[Path]:
        """``lfbd plot``: ``lfbd.plot()`` of this run."""
        from lfbd.steps import plot

        return plot(self, folder, kind=kind, colour=colour, dims=dims)

    def figure(self, kind: str = "trajectories", **options: Any) -> Any:
        """A matplotlib figure to show inline: ``"trajectories"``
        ([`trajectory_figure()`][lfbd.plots.trajectory_figure]) or ``"archive"``
        ([`archive_figure()`][lfbd.archive_views.archive_figure], ``colour`` and
        ``dims`` as options)."""
        if kind == "trajectories":
            from lfbd.plots import trajectory_figure

            return trajectory_figure(self, **options)
        if kind == "archive":
            from lfbd.archive_views import archive_figure

            return archive_figure(self, **options)
        raise ValueError(f"kind {kind!r} is not 'trajectories' or 'archive'.")

    def analyse(self) -> dict[str, Any]:
        """``lfbd analyse``: ``lfbd.analyse()`` of this run."""
        from lfbd.steps import analyse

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
                least likely elites ([`by_likelihood()`][lfbd.search.by_likelihood]).
            match_demo: A ``(T, state_dim)`` trajectory or a file holding one: the
                ``n`` (default 5) elites closest to it
                ([`closest_to_demo()`][lfbd.search.closest_to_demo]).
            constraint: An environment (name, spec or mapping): the elites still
                valid there ([`by_constraint()`][lfbd.search.by_constraint]), the
                ``n`` best or all.
            distance: ``match_demo``: ``"encoder"``, ``"hamming"`` or
                ``"euclidean"``.
            valid_only: ``likelihood`` and ``match_demo``: valid elites only.

        Returns:
            The found elites, one row each (their ``index`` in the archive).
        """
        from lfbd import search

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
        from lfbd.export import write_dataset
        from lfbd.layout import RunLayout
        from lfbd.minari_export import write_minari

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
        """``lfbd report``: [`write_report()`][lfbd.report.write_report]."""
        from lfbd.report import write_report

        return write_report(self, path)
