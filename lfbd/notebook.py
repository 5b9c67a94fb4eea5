"""A run's rich display in Jupyter (``Run._repr_html_``): its figures as a table and
its trajectory figure, inline.

The figure is drawn once per run object and kept (re-displaying a cell does not
re-simulate the elites).
"""

from __future__ import annotations

import base64
import html
import io
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lfbd.results import Run

__all__ = ["SUMMARY_KEYS", "run_html"]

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


def _figure_png(run: Run) -> str:
    """The trajectory figure as base64 PNG (drawn once, kept on the run)."""
    if run._figure_png is None:
        import matplotlib.pyplot as plt

        from lfbd.plots import trajectory_figure

        buffer = io.BytesIO()
        figure = trajectory_figure(run)
        figure.savefig(buffer, format="png", dpi=80)
        plt.close(figure)
        run._figure_png = base64.b64encode(buffer.getvalue()).decode("ascii")
    return run._figure_png


def run_html(run: Run) -> str:
    """An HTML summary of ``run``: name, folder, the figures of `SUMMARY_KEYS`, the
    mode counts of its analysis, and its trajectory figure."""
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
        figure = (
            f"<img alt='trajectories of {html.escape(run.config.name)}' "
            f"src='data:image/png;base64,{_figure_png(run)}' style='max-width:100%'>"
        )
    return f"<div class='lfbd-run'><table>{table}</table>{figure}</div>"
