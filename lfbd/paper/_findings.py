"""What a finding is: a claim of the paper, the runs it reads, a check that can fail.

A [`Finding`][lfbd.paper.Finding] is one claim of the paper (a table, a figure, a
section), the cells it needs (sweep cells, so finished runs are reused as ``lfbd
ablate`` reuses them) and a check that reads those runs
([`RunSet`][lfbd.paper._findings.RunSet]) and returns an
[`Outcome`][lfbd.paper._findings.Outcome]:
whether the claim holds, with the paper's figure and ours side by side. The thresholds
sit in each check, beside the claim. [`lfbd.paper`][lfbd.paper] runs the cells
and writes the report; [`lfbd.paper`][lfbd.paper] holds the paper's nine.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lfbd._run import Run, load_run
from lfbd.utils._atomic import atomic_path


@dataclass(frozen=True)
class Cell:
    """One experiment the findings need: a sweep cell with its own seeds.

    ``demos``, when given, makes the cell's demonstrations: they are written to
    ``DIR/<label>-demos.npz`` and the cell's ``demos.path`` points there.
    """

    label: str
    experiment: str
    settings: dict[str, Any] = field(default_factory=dict)
    quick_settings: dict[str, Any] = field(default_factory=dict)
    seeds: tuple[int, ...] = (0, 1, 2)
    demos: Callable[[], dict[str, np.ndarray]] | None = None

    def overrides(self, quick: bool, root: Path) -> dict[str, Any]:
        """The sweep cell: label, experiment and overrides, writing its
        demonstrations into ``root`` first when it makes its own."""
        settings = {**self.settings, **(self.quick_settings if quick else {})}
        if self.demos is not None:
            path = (root / f"{self.label}-demos.npz").resolve()
            arrays: dict[str, Any] = self.demos()
            with atomic_path(path) as tmp, tmp.open("wb") as handle:
                np.savez(handle, **arrays)
            settings["demos"] = {"path": str(path)}
        return {"label": self.label, "experiment": self.experiment, **settings}


class RunSet:
    """The finished runs of the cells, as a check reads them.

    Args:
        results: The sweep's results table (one row per (cell, seed)).
        folders: ``(label, seed) -> run folder``.
        quick: Whether the runs have the quick budgets.
    """

    def __init__(
        self,
        results: pd.DataFrame,
        folders: dict[tuple[str, int], Path],
        *,
        quick: bool = False,
    ) -> None:
        self.results = results
        self.folders = folders
        self.quick = quick

    def column(self, label: str, metric: str) -> np.ndarray:
        """``(seeds,)`` one metric of a cell's finished runs, by seed."""
        rows = self.results[
            (self.results["cell"] == label) & (self.results["status"] == "done")
        ].sort_values("seed")
        if rows.empty or metric not in rows:
            raise LookupError(f"no finished run of {label!r} reports {metric!r}")
        return rows[metric].to_numpy(dtype=float)

    def finished(self, label: str, seed: int = 0) -> bool:
        """Whether the run of one (cell, seed) finished (it was asked for and did
        not fail)."""
        rows = self.results
        if rows.empty:
            return False
        done = rows[(rows["cell"] == label) & (rows["seed"] == seed)]["status"]
        return bool((done == "done").any())

    def metric(self, label: str, prefix: str, suffix: str) -> str:
        """The one results column of a cell's runs that starts with ``prefix`` and
        ends with ``suffix`` (e.g. a constraint's figure, named after its
        environment)."""
        rows = self.results[self.results["cell"] == label].dropna(axis=1, how="all")
        found = [c for c in rows if c.startswith(prefix) and c.endswith(suffix)]
        if len(found) != 1:
            raise LookupError(
                f"the runs of {label!r} report {len(found)} columns "
                f"{prefix}...{suffix}, not one"
            )
        return found[0]

    def run(self, label: str, seed: int = 0) -> Run:
        """The loaded run of one (cell, seed)."""
        return load_run(self.folders[(label, seed)])

    def paths(self, labels: Sequence[str]) -> list[str]:
        """The run folders of the cells, for the report."""
        return [str(p) for (lab, _), p in sorted(self.folders.items()) if lab in labels]


@dataclass(frozen=True)
class Outcome:
    """What a check found: whether the claim holds, the paper's figures and ours
    (JSON-ready), a note for the report (an explanation where it does not), and
    optionally ``draw``, which writes the check's figure to the PNG path it is given
    (``DIR/<id>.png``, linked from the report)."""

    holds: bool
    paper: Any
    ours: Any
    note: str = ""
    draw: Callable[[Path], None] | None = None


@dataclass(frozen=True)
class Finding:
    """One claim of the paper and the check that tests it on our runs.

    Attributes:
        id: ``"F1"``...
        claim: The claim, in one sentence.
        source: Where the paper makes it.
        cells: Labels of the cells it reads.
        check: Reads a `RunSet`, returns an
            `Outcome`.
        quick: Whether its direction already holds at the quick budget.
        needs: ``(group, name)`` of the plugins it needs, found through the
            registry (skipped without them).
        full_cells: Cells it reads at the paper's budget only (its quick check
            leaves that part out).
    """

    id: str
    claim: str
    source: str
    cells: tuple[str, ...]
    check: Callable[[RunSet], Outcome]
    quick: bool = True
    needs: tuple[tuple[str, str], ...] = ()
    full_cells: tuple[str, ...] = ()

    def cells_for(self, quick: bool) -> tuple[str, ...]:
        """The cells it reads at the quick or the paper's budget."""
        return self.cells if quick else (*self.cells, *self.full_cells)
