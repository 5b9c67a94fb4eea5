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


def run_html(run: RunLike, png: str | None = None) -> str:
    """An HTML summary of ``run``: name, folder, the figures of `SUMMARY_KEYS`, the
    mode counts of its analysis, and its trajectory figure (``png``, from
    `figure_png()`; drawn here when not given)."""
    summary = run.summary or {}
    rows = [("run", run.config.name), ("folder", str(run.path or "(in memory)"))]
    rows += [(key, _format(summary[key])) for key in SUMMARY_KEYS if key in summary]
    modes = (summary.get("analysis") or {}).get("modes") or {}
    if modes.get("valid_elites"):
        counts = ", ".join(f"{k}: {v}" for k, v in modes["valid_elites"].items())
        rows.append(("valid elites per mode", counts))
    if summary.get("pending"):
        rows.append(("pending", ", ".join(map(str, summary["pending"]))))
    table = "".join(
        f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
        f"<td style='text-align:left'>{html.escape(v)}</td></tr>"
        for k, v in rows
    )
    figure = ""
    if len(run.archive):
        png = png or figure_png(run)
        figure = (
            f"<img alt='trajectories of {html.escape(run.config.name)}' "
            f"src='data:image/png;base64,{png}' style='max-width:100%'>"
        )
    return f"<div class='lfbd-run'><table>{table}</table>{figure}</div>"
