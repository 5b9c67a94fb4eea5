"""Ablation sweeps: every (cell, seed) of a grid of config overrides, tabulated.

A sweep file (YAML):

```yaml
name: encodings
base: planning-multimodal        # experiment name, or YAML path next to the file
grid:                            # cartesian product of these keys
  experiment: [planning-multimodal, planning-upper]   # `experiment` picks the base
  encoder.n_components: [10, 20]
cells:                           # and/or an explicit list of cells
  - {label: k5, encoder.n_components: 5, encoder.m: 3}   # `label` names the cell
seeds: [0, 1, 2]                 # default [0, 1, 2]
set: {evaluations: 100000}       # overrides applied to every run
metrics: [total_solutions, valid_solutions, wall_time_s, cpu_time_s]
resources_per_run: {CPU: 1}      # what each sweep worker holds (ray_address)
max_retries: 3                   # how often a run whose node died runs again
requires:                        # the package a name ships with, for skipped cells
  planning-multimodal-vae: lfbd-vae
```

[`run_sweep()`][lfbd.sweeps.run_sweep] runs every (cell, seed) into
``ablations/<name>/runs/<cell>/seed<k>``, skipping runs that already finished (their
``summary.json`` exists), recording a run that fails with its error and carrying on,
and reporting cells whose plugins are not installed as skipped; a run folder holding
a checkpoint of the run's config signed by you is resumed from it. Where the runs go
is an executor (`lfbd.sweeps._executors`): one after another, in a process pool
(``parallel``) or on the workers of a Ray cluster (``ray_address``,
`lfbd.sweeps._cluster`). The sweep file and its runs are `lfbd.sweeps._plan`'s. It
writes
``results.csv`` (one row per run), ``table.md`` (one row per cell, mean ± std over
seeds) and one bar plot per metric.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lfbd.store._layout import RunLayout
from lfbd.sweeps._executors import SweepExecutor, executor_for
from lfbd.sweeps._plan import (
    Sweep,
    SweepJob,
    finished_row,
    load_sweep,
    plan,
)
from lfbd.utils._atomic import atomic_path, atomic_write_text, save_figure

# The sweep file and its runs live in lfbd.sweeps._plan; they are named here too,
# where a sweep is run from.


def _metric_column(results: pd.DataFrame, metric: str) -> str | None:
    """The results column of a metric: its exact name or a nested ``...metric``."""
    if metric in results.columns:
        return metric
    nested = [c for c in results.columns if c.endswith(f".{metric}")]
    return nested[0] if nested else None


def run_sweep(
    sweep: Sweep,
    *,
    out: str | Path | None = None,
    seeds: Sequence[int] | None = None,
    overrides: Sequence[str] = (),
    parallel: int = 1,
    log: Callable[[str], None] = print,
    allow_import_targets: bool = False,
    ray_address: str | None = None,
    executor: SweepExecutor | None = None,
) -> pd.DataFrame:
    """Runs every unfinished (cell, seed) of ``sweep`` and writes the outputs.

    Args:
        sweep: A loaded sweep.
        out: Output folder (default ``ablations/<name>``).
        seeds: Replaces the sweep's seeds.
        overrides: ``key=value`` overrides applied to every run, after the sweep's.
        parallel: Runs executed side by side: a process pool, or with
            ``ray_address="local"`` the CPUs of an embedded Ray cluster.
        ray_address: Run every (cell, seed) on sweep workers of this Ray cluster
            (``"local"`` for an embedded one; see `lfbd.sweeps._cluster`),
            each holding the sweep's ``resources_per_run``; a run is run again up
            to the sweep's ``max_retries`` times when its node is lost.
        log: Called with one line per run.
        allow_import_targets: Let the sweep's configs name ``"module:attr"`` import
            targets (sweeps you wrote yourself only).
        executor: Where the runs execute (a
            `lfbd.sweeps._executors` strategy); by default the one
            ``parallel`` and ``ray_address`` ask for
            ([`executor_for()`][lfbd.sweeps._executors.executor_for]).

    Returns:
        The results table (one row per run), as written to ``results.csv``.
    """
    root = sweep_folder(sweep, out)
    planned = plan(sweep, root, seeds)
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for i, p in enumerate(planned):
        if p.finished:
            rows[i] = finished_row(p)
            log(f"[{i + 1}/{len(planned)}] {p.label} seed {p.seed}: already done")
        else:
            todo.append((i, p))
    if todo:
        chosen = executor or executor_for(parallel, ray_address, len(todo))
        job = SweepJob(
            sweep, todo, list(overrides), allow_import_targets, len(planned), log
        )
        rows.update(chosen.run(job))
    results = pd.DataFrame([rows[i] for i in range(len(planned))])
    root.mkdir(parents=True, exist_ok=True)
    with atomic_path(root / "results.csv") as tmp:
        results.to_csv(tmp, index=False)
    table = summarise(results, sweep)
    atomic_write_text(root / "table.md", _markdown(table, results, sweep))
    _plot(table, sweep, root)
    return results


def sweep_folder(sweep: Sweep, out: str | Path | None = None) -> Path:
    """Where a sweep writes: ``out``, by default ``ablations/<name>``."""
    return Path(out) if out is not None else Path("ablations") / sweep.name


def ablate(sweep: Sweep | str | Path, **options: Any) -> pd.DataFrame:
    """What ``lfbd ablate`` does (``lfbd.ablate`` at the top level): runs a sweep
    given as a [`Sweep`][lfbd.sweeps.Sweep], a sweep file or a shipped sweep's
    name (``"encodings"``).

    Args:
        sweep: The sweep.
        **options: Those of [`run_sweep()`][lfbd.sweeps.run_sweep] (``out``,
            ``seeds``, ``overrides``, ``parallel``, ``ray_address``, ...).

    Returns:
        One row per (cell, seed), as ``results.csv``.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    return run_sweep(sweep, **options)


def summarise(results: pd.DataFrame, sweep: Sweep) -> pd.DataFrame:
    """One row per cell: mean and std over finished seeds of every metric."""
    done = results[results["status"] == "done"]
    rows = []
    for label in dict.fromkeys(results["cell"]):
        cell = done[done["cell"] == label]
        row: dict[str, Any] = {"cell": label, "runs": len(cell)}
        for metric in sweep.metrics:
            column = _metric_column(results, metric)
            values = pd.to_numeric(
                cell[column] if column else pd.Series(dtype=float), errors="coerce"
            ).dropna()
            row[f"{metric}_mean"] = float(values.mean()) if len(values) else np.nan
            row[f"{metric}_std"] = float(values.std(ddof=0)) if len(values) else np.nan
        statuses = results[results["cell"] == label]["status"]
        row["status"] = ", ".join(
            f"{n} {s}" for s, n in statuses.value_counts().items()
        )
        rows.append(row)
    return pd.DataFrame(rows)


def _format(mean: float, std: float) -> str:
    """``mean ± std`` with as many digits as the magnitude deserves."""
    if np.isnan(mean):
        return "—"
    if abs(mean) >= 100:
        return f"{mean:.0f} ± {std:.0f}"
    if abs(mean) >= 1:
        return f"{mean:.2f} ± {std:.2f}"
    return f"{mean:.3g} ± {std:.2g}"


def _markdown(table: pd.DataFrame, results: pd.DataFrame, sweep: Sweep) -> str:
    header = ["cell", "runs", *sweep.metrics, "status"]
    lines = [
        f"# {sweep.name}",
        "",
        "Mean ± std over seeds of the finished runs.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for _, row in table.iterrows():
        values = [_format(row[f"{m}_mean"], row[f"{m}_std"]) for m in sweep.metrics]
        lines.append(
            f"| {row['cell']} | {row['runs']} | "
            + " | ".join(values)
            + f" | {row['status']} |"
        )
    problems = results[results["status"] != "done"]
    if len(problems):
        lines += ["", "Not finished:", ""]
        lines += [
            f"- {r['cell']} seed {r['seed']}: {r['status']} ({r['error']})"
            for _, r in problems.iterrows()
        ]
    return "\n".join(lines) + "\n"


def _plot(table: pd.DataFrame, sweep: Sweep, root: Path) -> None:
    import matplotlib

    from lfbd.utils._matplotlib_backend import backend, plain_text

    matplotlib.use(backend())
    import matplotlib.pyplot as plt

    for metric in sweep.metrics:
        fig, ax = plt.subplots(figsize=(max(5, 0.9 * len(table) + 2), 4))
        ax.bar(
            range(len(table)),
            table[f"{metric}_mean"],
            yerr=table[f"{metric}_std"],
            capsize=4,
            color="tab:blue",
        )
        ax.set_xticks(range(len(table)), table["cell"], rotation=30, ha="right")
        ax.set_ylabel(metric)
        seeds = int(table["runs"].max()) if len(table) else 0
        over = f"over {seeds} seeds" if seeds else "over seeds"
        # Two lines: one would be cut off over a sweep of few cells.
        title = f"{sweep.name}: {metric}\nmean ± std {over}"
        ax.set_title(plain_text(title), fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        fig.tight_layout()
        save_figure(fig, root / f"{metric}.png")
    from lfbd.views._archive_views import plot_growth, sweep_metrics

    growth = sweep_metrics(root)
    if growth:
        path = RunLayout(root).archive_growth_plot
        plot_growth(growth, path, f"{sweep.name}: archive growth")
