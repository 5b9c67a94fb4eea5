"""A run's rich display in Jupyter (``Run._repr_html_``): its figures as a table and
its trajectory figure, inline.

`Run` draws the figure once and keeps it (re-displaying a cell does not re-simulate
the elites).
"""

from __future__ import annotations

import base64
import html
import io
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lfbd.views._run_like import RunLike

#: The summary's figures shown in the table, in this order (those the run has).
SUMMARY_KEYS = (
    "evaluations",
    "total_solutions",
    "valid_solutions",
    "qd_score",
    "coverage",
    "best_reward",
    "wall_time_s",
    "rollouts_per_s",
)


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) < 1e5 else f"{value:,.0f}"
    if isinstance(value, int) and not isinstance(value, bool):
        return f"{value:,}"
    return str(value)


def figure_png(run: RunLike) -> str:
    """The run's trajectory figure as a base64 PNG."""
    import matplotlib.pyplot as plt

    from lfbd.views._plots import trajectory_figure

    buffer = io.BytesIO()
    figure = trajectory_figure(run)
    figure.savefig(buffer, format="png", dpi=80)
    plt.close(figure)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _summary_rows(summary: Any) -> list[tuple[str, str]]:
    """The table's rows from a summary read from a folder (anything may be there:
    what is not of the expected type is shown as text or left out)."""
    if not isinstance(summary, dict):
        return []
    rows = [(key, _format(summary[key])) for key in SUMMARY_KEYS if key in summary]
    analysis = summary.get("analysis")
    modes = analysis.get("modes") if isinstance(analysis, dict) else None
    counts = modes.get("valid_elites") if isinstance(modes, dict) else None
    if isinstance(counts, dict) and counts:
        shown = ", ".join(f"{k}: {_format(v)}" for k, v in counts.items())
        rows.append(("valid elites per mode", shown))
    pending = summary.get("pending")
    if pending:
        listed = pending if isinstance(pending, list) else [pending]
        rows.append(("pending", ", ".join(map(str, listed))))
    return rows


def run_html(run: RunLike, png: str | None = None) -> str:
    """An HTML summary of ``run``: name, folder, the figures of `SUMMARY_KEYS`, the
    mode counts of its analysis, and its trajectory figure (``png``, from
    `figure_png()`; none when not given). Every value is escaped as text."""
    name = str(run.config.name)
    rows = [("run", name), ("folder", str(run.path or "(in memory)"))]
    rows += _summary_rows(run.summary)
    table = "".join(
        f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
        f"<td style='text-align:left'>{html.escape(str(v))}</td></tr>"
        for k, v in rows
    )
    figure = ""
    if png is not None:
        figure = (
            f"<img alt='trajectories of {html.escape(name)}' "
            f"src='data:image/png;base64,{png}' style='max-width:100%'>"
        )
    return f"<div class='lfbd-run'><table>{table}</table>{figure}</div>"
