"""``lfbd reproduce``: the runs the paper's findings need, their checks, the report.

The findings themselves, each a claim of the paper with a check that can fail, are in
[`lfbd.paper`][lfbd.paper] (what a finding is: [`lfbd.paper`][lfbd.paper]).
This module runs the cells they read (as one sweep, so finished runs are reused as
``lfbd ablate`` reuses them) and writes what the checks say.

`reproduce()` runs the needed runs and writes
``DIR/findings.json`` (a list of ``{"id", "claim", "source", "holds", "paper", "ours",
"runs"}``), ``DIR/tables.json`` (the paper's tables beside ours,
`lfbd.paper._tables`; a full run also runs the tables' own cells) and
``DIR/report.md`` with ``DIR/findings.png`` (the archive sizes compared);
each record also says its ``"budget"`` (``"quick"`` or ``"paper"``). ``quick=True``
runs small budgets (minutes on a 2-core machine) and checks only the findings whose
direction already holds there ([`Finding.quick`][lfbd.paper.Finding]); the
others are reported as not checked.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lfbd.paper._checks import CELLS, FINDINGS
from lfbd.paper._findings import Cell, Finding, RunSet
from lfbd.paper._tables import TABLE_CELLS, table_records, tables_markdown
from lfbd.registry import _plugins as plugins
from lfbd.sweeps._ablation import Sweep, plan, run_sweep
from lfbd.utils._atomic import atomic_write_text, refuse_links, save_figure

# -- the run ---------------------------------------------------------------------


def _chosen(only: Sequence[str] | None) -> list[Finding]:
    known = {f.id: f for f in FINDINGS}
    if only is None:
        return list(FINDINGS)
    unknown = [i for i in only if i not in known]
    if unknown:
        raise ValueError(
            f"unknown finding {unknown[0]!r}; the findings are {', '.join(known)}."
        )
    return [known[i] for i in only]


def _missing(finding: Finding) -> list[str]:
    """The plugins a finding needs that are not registered, as ``group 'name'``."""
    return [
        f"the {group[:-1]} plugin {name!r}"
        for group, name in finding.needs
        if name not in plugins.available(group)
    ]


def reproduce(
    out: str | Path = "reproduce",
    *,
    quick: bool = False,
    only: Sequence[str] | None = None,
    parallel: int = 1,
    ray_address: str | None = None,
    log: Callable[[str], None] = print,
) -> list[dict[str, Any]]:
    """Runs the experiments behind the findings and checks each.

    Args:
        out: Output folder: ``runs/`` (reused by a later call), ``findings.json``
            and ``report.md``.
        quick: Small budgets; only the findings marked ``quick`` are checked.
        only: Finding ids to check (default: all).
        parallel: Runs side by side (as ``lfbd ablate --parallel``).
        ray_address: Run on this Ray cluster (as ``lfbd ablate --ray-address``).
        log: Called with one line per run and per finding.

    Returns:
        One dict per finding, as written to ``findings.json``.
    """
    root = Path(out)
    findings = _chosen(only)
    checked = [f for f in findings if (f.quick or not quick) and not _missing(f)]
    labels = {label for f in checked for label in f.cells_for(quick)}
    tabled = only is None and not quick  # the tables' own cells: a full run only
    if tabled:
        labels |= {c.label for c in TABLE_CELLS}
    root.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    runs = _run_cells(
        [c for c in (*CELLS, *TABLE_CELLS) if c.label in labels],
        root,
        quick=quick,
        parallel=parallel,
        ray_address=ray_address,
        log=log,
    )
    state = {True: "holds", False: "DOES NOT HOLD", None: "not checked"}
    records = []
    for finding in findings:
        records.append(_record(finding, runs, root, quick=quick))
        log(f"{finding.id} {state[records[-1]['holds']]}: {finding.claim}")
    atomic_write_text(
        root / "findings.json", json.dumps(records, indent=2, default=str)
    )
    tables = table_records(runs)
    atomic_write_text(root / "tables.json", json.dumps(tables, indent=2) + "\n")
    report = _report(records, quick=quick, seconds=time.perf_counter() - started)
    if _figure(runs, root / "findings.png"):
        report += "\n![Archive sizes, ours and the paper's](findings.png)\n"
    report += "\n## The paper's tables beside ours\n\n" + tables_markdown(tables)
    atomic_write_text(root / "report.md", report)
    return records


def _run_cells(
    cells: list[Cell],
    root: Path,
    *,
    quick: bool,
    parallel: int,
    ray_address: str | None,
    log: Callable[[str], None],
) -> RunSet:
    """Runs the cells (one sweep per set of seeds, under ``root/runs``), reusing
    the runs that finished before."""
    tables, folders = [], {}
    for seeds in sorted({c.seeds for c in cells}):
        group = [c for c in cells if c.seeds == seeds]
        sweep = Sweep(
            name="reproduce-quick" if quick else "reproduce",
            cells=[c.overrides(quick, root) for c in group],
            seeds=list(seeds),
            metrics=["total_solutions", "valid_solutions", "wall_time_s"],
        )
        folder = root / "runs" / ("seeds-" + "-".join(map(str, seeds)))
        refuse_links(folder, root)  # the sweep's results go only where it is named
        tables.append(
            run_sweep(
                sweep, out=folder, parallel=parallel, ray_address=ray_address, log=log
            )
        )
        for planned in plan(sweep, folder):
            folders[(planned.label, planned.seed)] = planned.path
    results = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    return RunSet(results, folders, quick=quick)


def _record(finding: Finding, runs: RunSet, root: Path, *, quick: bool) -> dict:
    """A finding's record of ``findings.json``: checked, or why not."""
    record: dict[str, Any] = {
        "id": finding.id,
        "claim": finding.claim,
        "source": finding.source,
        "budget": "quick" if quick else "paper",
    }
    missing = _missing(finding)
    if missing:
        record.update(holds=None, checked=False, why=f"needs {', '.join(missing)}")
        return record
    if quick and not finding.quick:
        record.update(
            holds=None,
            checked=False,
            why="its direction needs the paper's budget: run without --quick",
        )
        return record
    try:
        outcome = finding.check(runs)
    except LookupError as error:  # a run failed or was skipped
        record.update(holds=False, checked=True, why=str(error))
    else:
        record.update(
            holds=bool(outcome.holds),
            checked=True,
            paper=outcome.paper,
            ours=outcome.ours,
            note=outcome.note,
        )
        if outcome.draw is not None:
            figure = f"{finding.id.lower()}.png"
            outcome.draw(root / figure)
            record["figure"] = figure
    record["runs"] = [  # relative to the output folder, which may move
        os.path.relpath(path, root) for path in runs.paths(finding.cells_for(quick))
    ]
    return record


def _plain(value: Any) -> str:
    """A finding's figures as text: ``key: value; ...`` for dicts, nested alike."""
    if isinstance(value, dict):
        return "; ".join(f"{k}: {_plain(v)}" for k, v in value.items())
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def findings_markdown(
    records: list[dict[str, Any]], *, level: int = 2, figures: str | None = ""
) -> str:
    """Markdown of ``findings.json`` records: a table of every finding (whether it
    holds), then one section per checked finding with the paper's figures and ours.

    Args:
        records: As `reproduce()` returns them.
        level: Heading level of the sections (2: ``##``).
        figures: Where a finding's figure (``record["figure"]``) lies, relative to
            the page (``""``: beside it, as in ``report.md``); None: not linked.
    """
    state = {True: "yes", False: "**no**", None: "not checked"}
    budgets = {r.get("budget", "paper") for r in records}
    lines = [
        "Budgets: "
        + (
            "the paper's."
            if budgets == {"paper"}
            else "the quick ones of `lfbd reproduce --quick`."
            if budgets == {"quick"}
            else "mixed."
        )
        + _tally(records),
        "",
        "| id | source | claim | holds |",
        "|---|---|---|---|",
    ]
    for r in records:
        holds = state[r["holds"]]
        if r["holds"] is None:
            holds += f" ({r.get('why')})"
        lines.append(f"| {r['id']} | {r['source']} | {r['claim']} | {holds} |")
    for r in records:
        if not r.get("checked"):
            continue
        lines += ["", f"{'#' * level} {r['id']}: {r['source']}", "", r["claim"], ""]
        if "ours" not in r:
            lines.append(f"Not computed: {r['why']}")
            continue
        lines += [f"- paper: {_plain(r['paper'])}", f"- ours: {_plain(r['ours'])}"]
        if r.get("note"):
            lines.append(f"- note: {r['note']}")
        if r.get("figure") and figures is not None:
            lines += ["", f"![{r['id']}]({figures}{r['figure']})"]
    return "\n".join(lines) + "\n"


def _tally(records: list[dict[str, Any]]) -> str:
    """`` 8 of the 9 checked findings hold; F6 does not.`` (`` It holds.`` for one)."""
    checked = [r for r in records if r.get("checked")]
    failed = [r["id"] for r in checked if not r["holds"]]
    if len(checked) == 1:  # lfbd reproduce --only F3
        return f" It {'does not hold' if failed else 'holds'}."
    tally = f" {len(checked) - len(failed)} of the {len(checked)} checked findings hold"
    if failed:
        verb = "does" if len(failed) == 1 else "do"
        tally += f"; {', '.join(failed)} {verb} not"
    return tally + "."


#: The archive-size panels of ``findings.png``: (title, [(cell, label, paper total)]).
SIZE_PANELS = (
    (
        "F1, Table 2: planning",
        [
            ("planning-multimodal", "multimodal", 7703),
            ("planning-upper", "upper", 2329),
            ("planning-lower", "lower", 3920),
        ],
    ),
    (
        "F3, Tables 2-3: highway, top-6 vs + likelihood",
        [
            (f"highway-{side}{extra}", f"{side}{mark}", paper)
            for side, (plain, more) in {
                "multimodal": (3900, 4781),
                "upper": (1657, 1919),
                "lower": (1187, 1237),
            }.items()
            for extra, mark, paper in (("", "", plain), ("-likelihood", " +L", more))
        ],
    ),
    (
        "F4, App. A.5.2: mixture components",
        [("gmm-K20", "K=20", 3810), ("gmm-K10", "K=10", 1163), ("gmm-K5", "K=5", 120)],
    ),
)


def _figure(runs: RunSet, path: Path) -> bool:
    """``findings.png``: the archive sizes the findings compare, ours (mean ± std
    over seeds) beside the paper's; returns whether there was anything to draw."""
    import matplotlib

    from lfbd.utils._matplotlib_backend import backend

    matplotlib.use(backend())
    import matplotlib.pyplot as plt

    panels = []
    for title, bars in SIZE_PANELS:
        drawn = []
        for cell, label, paper in bars:
            try:
                totals = runs.column(cell, "total_solutions")
            except LookupError:
                continue
            drawn.append((label, float(np.mean(totals)), float(np.std(totals)), paper))
        if drawn:
            panels.append((title, drawn))
    if not panels:
        return False
    fig, axes = plt.subplots(
        1, len(panels), figsize=(4.6 * len(panels), 4), squeeze=False
    )
    for ax, (title, drawn) in zip(axes[0], panels, strict=True):
        x = np.arange(len(drawn))
        labels, means, stds, papers = zip(*drawn, strict=True)
        ax.bar(
            x - 0.2, means, 0.4, yerr=stds, capsize=3, label="lfbd", color="tab:blue"
        )
        ax.bar(x + 0.2, papers, 0.4, label="paper", color="0.6")
        ax.set_xticks(x, labels, rotation=30, ha="right")
        ax.set_ylabel("total solutions")
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].legend()
    budget = "quick budgets" if runs.quick else "the paper's budgets"
    fig.suptitle(f"Archive sizes, lfbd ({budget}) and the paper")
    fig.tight_layout()
    save_figure(fig, path)
    return True


def _report(records: list[dict[str, Any]], *, quick: bool, seconds: float) -> str:
    """``report.md``: the findings' table and sections
    (`findings_markdown()`)."""
    mode = "quick budgets (`--quick`)" if quick else "the paper's budgets"
    head = (
        "# The paper's findings, checked\n\n"
        f"Runs at {mode}. Generated by `lfbd reproduce` in {seconds / 60:.1f} min "
        "(runs already in its folder are reused, not timed again); the figures are "
        "`findings.json`'s.\n\n"
    )
    return head + findings_markdown(records)
