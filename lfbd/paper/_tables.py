"""The paper's tables beside ours, computed from the runs: nothing typed but the
paper's own numbers.

Each [`Table`][lfbd.paper._tables.Table] lists rows of the paper (its label, the
paper's total and valid solutions as printed) and, per archive profile, the cell of
`lfbd.paper._checks` whose runs give our numbers (mean ± std over its seeds).
``lfbd reproduce`` (full) runs every cell the tables name (`TABLE_CELLS` besides the
findings' own) and writes ``DIR/tables.json``; `tables_markdown()` renders it for
``report.md`` and for the docs (``<!-- lfbd-tables: PATH -->``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lfbd.paper._checks import (
    NO_RECHECK,
    PAPER_PROFILE,
    QUICK_HIGHWAY,
    QUICK_PLANNING,
    recheck_figures,
)
from lfbd.paper._checks import _mean_std as _findings_mean_std
from lfbd.paper._findings import Cell, RunSet

#: The archive profiles compared (see the reproducing page's "Two archive profiles").
PROFILES = ("paper", "hashed")


@dataclass(frozen=True)
class Row:
    """One row of a paper table.

    Attributes:
        label: What the row is (``"planning multimodal, top-6 of 20"``).
        paper: The paper's total and valid solutions, as it prints them.
        cells: Profile -> the cell whose runs give ours.
    """

    label: str
    paper: tuple[str, str]
    cells: dict[str, str]


@dataclass(frozen=True)
class Table:
    """One table of the paper, with our runs beside it."""

    id: str
    title: str
    rows: tuple[Row, ...]


def _planning(side: str, likelihood: bool) -> dict[str, str]:
    name = f"planning-{side}{'-likelihood' if likelihood else ''}"
    hashed = "gmm-K20" if name == "planning-multimodal-likelihood" else name
    return {"paper": f"{name}-paper", "hashed": hashed}


def _highway(side: str, likelihood: bool) -> dict[str, str]:
    name = f"highway-{side}{'-likelihood' if likelihood else ''}"
    return {"paper": f"{name}-paper", "hashed": name}


#: The paper's Table 2 (top-6 codes) and Table 3 (+ likelihood), as printed.
PAPER_TABLE_2 = {
    ("planning", "multimodal"): ("7703 ± 20", "6584 ± 38"),
    ("planning", "upper"): ("2329 ± 47", "1999 ± 27"),
    ("planning", "lower"): ("3920 ± 29", "3314 ± 34"),
    ("highway", "multimodal"): ("3900 ± 59", "1009 ± 42"),
    ("highway", "upper"): ("1657 ± 33", "464 ± 16"),
    ("highway", "lower"): ("1187 ± 14", "261 ± 9"),
}
PAPER_TABLE_3 = {
    ("planning", "multimodal"): ("3810 ± 16", "3554 ± 6"),
    ("planning", "upper"): ("2685 ± 12", "2415 ± 15"),
    ("planning", "lower"): ("3761 ± 27", "3270 ± 7"),
    ("franka", "multimodal"): ("8581 ± 24", "6948 ± 48"),
    ("highway", "multimodal"): ("4781 ± 23", "1116 ± 25"),
    ("highway", "upper"): ("1919 ± 64", "515 ± 25"),
    ("highway", "lower"): ("1237 ± 40", "260 ± 11"),
}
_CELLS_OF = {"planning": _planning, "highway": _highway}
_COMPONENTS = {"multimodal": 20, "upper": 10, "lower": 10}


def _row(task: str, side: str, likelihood: bool) -> Row:
    table = PAPER_TABLE_3 if likelihood else PAPER_TABLE_2
    if task == "franka":
        cells = {"paper": "franka-paper", "hashed": "franka"}
        code = "top-6 of 25 + likelihood"
    else:
        cells = _CELLS_OF[task](side, likelihood)
        code = f"top-6 of {_COMPONENTS[side]}{' + likelihood' if likelihood else ''}"
    return Row(f"{task} {side}, {code}", table[(task, side)], cells)


TABLES: tuple[Table, ...] = (
    Table(
        "table-2",
        "Table 2: total and valid solutions, top-6 codes",
        tuple(_row(task, side, False) for task, side in PAPER_TABLE_2),
    ),
    Table(
        "table-3",
        "Table 3: total and valid solutions, top-6 codes + likelihood",
        tuple(_row(task, side, True) for task, side in PAPER_TABLE_3),
    ),
    Table(
        "gmm-components",
        "App. A.5.2: fewer mixture components (planning multimodal, + likelihood)",
        (
            Row(
                "K = 20, top-6 + likelihood",
                ("3810 ± 16", "3554 ± 6"),
                {"paper": "planning-multimodal-likelihood-paper", "hashed": "gmm-K20"},
            ),
            Row(
                "K = 10, top-6 + likelihood",
                ("1163", "854"),
                {"paper": "gmm-K10-paper", "hashed": "gmm-K10"},
            ),
            Row(
                "K = 5, top-3 + likelihood",
                ("120", "105"),
                {"paper": "gmm-K5-paper", "hashed": "gmm-K5"},
            ),
        ),
    ),
)

_SIDES = ("multimodal", "upper", "lower")

#: The cells the tables read besides the findings' own (`lfbd.paper._checks.CELLS`):
#: the paper profile of every planning and highway row, the single-mode likelihood
#: rows, and the Franka arm in both profiles (one seed: a run is minutes).
TABLE_CELLS: tuple[Cell, ...] = (
    *(
        Cell(
            f"planning-{s}-likelihood",
            f"planning-{s}-likelihood",
            quick_settings=QUICK_PLANNING,
        )
        for s in ("upper", "lower")
    ),
    *(
        Cell(
            f"planning-{s}{x}-paper", f"planning-{s}{x}", PAPER_PROFILE, QUICK_PLANNING
        )
        for s in ("upper", "lower")
        for x in ("", "-likelihood")
    ),
    *(
        Cell(
            f"highway-{s}{x}-paper",
            f"highway-{s}{x}",
            PAPER_PROFILE,
            {**NO_RECHECK, **QUICK_HIGHWAY},
        )
        for s in _SIDES
        for x in ("", "-likelihood")
    ),
    *(
        Cell(
            f"gmm-K{k}-paper",
            "planning-multimodal-likelihood",
            {"encoder.n_components": k, "encoder.m": m, **PAPER_PROFILE},
            QUICK_PLANNING,
        )
        for k, m in ((10, 6), (5, 3))
    ),
    Cell("franka", "franka-multimodal", seeds=(0,)),
    Cell("franka-paper", "franka-multimodal", PAPER_PROFILE, seeds=(0,)),
)


def _ours(runs: RunSet, cell: str) -> dict[str, Any] | None:
    """Our total and valid solutions of a cell (mean ± std over its seeds, and how
    many seeds), or None when it has no finished run."""
    try:
        total = runs.column(cell, "total_solutions")
        valid = runs.column(cell, "valid_solutions")
    except LookupError:
        return None
    return {
        "total": _mean_std(total),
        "valid": _mean_std(valid),
        "valid_share": float(np.mean(valid) / max(np.mean(total), 1.0)),
        "seeds": len(total),
        "recheck": recheck_figures(runs, cell),
    }


def _mean_std(values: np.ndarray) -> str:
    """As the findings print it (`lfbd.paper._checks`), without ``± 0`` for one seed."""
    return f"{values[0]:.0f}" if len(values) == 1 else _findings_mean_std(values)


def table_records(runs: RunSet) -> list[dict[str, Any]]:
    """``tables.json``: per table its ``id``, ``title``, ``budget`` and ``rows``
    (``label``, ``paper`` ``[total, valid]``, ``ours`` per profile: `_ours()`,
    None where its cell has no finished run)."""
    return [
        {
            "id": table.id,
            "title": table.title,
            "budget": "quick" if runs.quick else "paper",
            "rows": [
                {
                    "label": row.label,
                    "paper": list(row.paper),
                    "ours": {p: _ours(runs, row.cells[p]) for p in PROFILES},
                }
                for row in table.rows
            ],
        }
        for table in TABLES
    ]


def tables_markdown(records: list[dict[str, Any]], *, level: int = 3) -> str:
    """Markdown of ``tables.json``: one table per paper table, the paper's total and
    valid solutions beside ours in each profile (``—``: not run here)."""
    lines: list[str] = []
    for table in records:
        lines += [
            f"{'#' * level} {table['title']}",
            "",
            "| row | paper total | paper valid | `paper` profile total | valid "
            "| `hashed` total | valid |",
            "|---|---|---|---|---|---|---|",
        ]
        seeds = set()
        rechecks = []
        for row in table["rows"]:
            cells = [row["label"], *row["paper"]]
            for profile in PROFILES:
                ours = row["ours"][profile]
                cells += ["—", "—"] if ours is None else [ours["total"], ours["valid"]]
                if ours is not None:
                    seeds.add(ours["seeds"])
                    if ours.get("recheck"):
                        rechecks.append(ours["recheck"])
            lines.append("| " + " | ".join(cells) + " |")
        budget = "the paper's" if table["budget"] == "paper" else "the quick"
        counted = " or ".join(str(s) for s in sorted(seeds)) or "no"
        lines += [
            "",
            f"Ours at {budget} budgets, mean ± std over {counted} seeds (one seed: "
            "no ±); — where the cell was not run.",
        ]
        if rechecks:
            disagreements = sum(r["disagreements"] for r in rechecks)
            elites = sum(r["elites"] for r in rechecks)
            lines.append(
                "Valid solutions re-checked in the real simulator where a run "
                f"trained on a twin: {disagreements:,} disagreements in {elites:,} "
                "elites re-simulated (every valid one and a sample of the others)."
            )
        lines.append("")
    return "\n".join(lines)
