"""``lfbd report``: a run as one self-contained, interactive HTML file.

The file holds everything it shows: the run's figures as JSON, the scene behind the
trajectories as a PNG drawn by the environment's ``plot_background``, and
plotly.js itself (from the ``plotly`` package: ``pip install 'lfbd[report]'``). No
CDN, no server: it opens offline and still works when mailed.

What it shows (`report_data()` builds the data, ``report_template.html`` draws it):

- the summary's figures;
- the elites' trajectories coloured by likelihood, over the demonstrations, with
  filters by mode, validity and least likelihood, and one search's results;
- the elites by likelihood and objective: hovering one (or its trajectory) shows its
  parameters and figures and highlights its trajectory;
- every search result the run folder holds (``search/*.csv``), as a table.

A run of more than `MAX_ELITES` elites shows a seeded random subset (said on the
page); the search results are always among them.
"""

from __future__ import annotations

import base64
import html
import io
import json
import re
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from lfbd.errors import LfbdError
from lfbd.store._layout import RunLayout
from lfbd.store._run_files import read_search_results
from lfbd.utils._atomic import atomic_write_text
from lfbd.views._run_like import RunLike, resimulate


class ReportError(LfbdError, ValueError):
    """A file of the run folder cannot go into the report; the message names it."""


#: At most this many elites are drawn: every one's trajectory is in the file (a
#: planning elite: 50 states, about 1 kB of JSON).
MAX_ELITES = 1000

#: Digits kept of a state coordinate (the file's size, not the picture).
_DIGITS = 4


def _rounded(array: np.ndarray) -> Any:
    """Finite floats rounded for JSON; NaN and infinities as None."""
    array = np.round(np.asarray(array, dtype=np.float64), _DIGITS)
    values = array.astype(object)
    values[~np.isfinite(array)] = None
    return values.tolist()


def _chosen_elites(run: RunLike, searched: set[int]) -> np.ndarray:
    """Positions in ``archive.data()`` of the elites drawn: all, or a seeded subset
    that keeps every searched one."""
    data = run.archive.data("index")
    count = len(data)
    if count <= MAX_ELITES:
        return np.arange(count)
    found = np.flatnonzero(np.isin(data, list(searched)))
    rest = np.setdiff1d(np.arange(count), found)
    rng = np.random.default_rng(0)
    extra = rng.choice(rest, max(MAX_ELITES - len(found), 0), replace=False)
    return np.sort(np.concatenate([found, extra]))


def _searches(run: RunLike) -> list[dict[str, Any]]:
    """The run folder's search results: name, archive indices, table rows."""
    if run.path is None:
        return []
    folder = RunLayout(run.path).search
    results = []
    occupied = run.archive.data("index")
    cells = int(occupied.max()) + 1 if len(occupied) else 0  # past the last elite's
    for path in sorted(folder.glob("*.csv")) if folder.is_dir() else []:
        frame = read_search_results(path, cells)
        if frame is None:
            continue  # not a search of elites (no archive index column)
        indices = frame["index"].tolist()
        hidden = ("solution_", "measures_")  # in the details of a hovered elite
        shown = [str(c) for c in frame.columns if not str(c).startswith(hidden)]
        table = frame[shown].round(_DIGITS).replace([np.inf, -np.inf], np.nan)
        rows = table.astype(object).where(table.notna(), None)
        results.append(
            {
                "name": path.stem,
                "indices": indices,
                "columns": shown,
                "rows": rows.to_numpy().tolist(),
            }
        )
    return results


def _background(run: RunLike, states: list[np.ndarray]) -> dict[str, Any]:
    """The environment's scene as a PNG data URI and the axis ranges it spans."""
    import matplotlib

    from lfbd.utils._matplotlib_backend import backend

    matplotlib.use(backend())
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_axes((0, 0, 1, 1))
    run.environment.plot_background(ax)
    points = np.concatenate([s[:, :2] for s in states]) if states else np.zeros((1, 2))
    ax.update_datalim(points)
    ax.autoscale_view()
    ax.set_aspect("auto")
    x_range, y_range = ax.get_xlim(), ax.get_ylim()
    ax.set_axis_off()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, transparent=True)
    plt.close(fig)
    image = base64.b64encode(buffer.getvalue()).decode("ascii")
    return {
        "image": f"data:image/png;base64,{image}",
        "x": [float(v) for v in x_range],
        "y": [float(v) for v in y_range],
    }


def _summary_rows(summary: dict[str, Any]) -> list[list[Any]]:
    """The summary's scalar figures, as ``[key, value]`` rows."""
    rows = []
    for key, value in summary.items():
        if isinstance(value, float) and not np.isfinite(value):
            value = str(value)
        if isinstance(value, bool | int | float | str) and key != "pending":
            rows.append([key, round(value, 4) if isinstance(value, float) else value])
    return rows


def report_data(run: RunLike) -> dict[str, Any]:
    """Everything the report shows, JSON-ready.

    Returns:
        ``name``, ``summary`` (``[key, value]`` rows), ``score_label``,
        ``total_elites``, ``demos`` (``(k, T, 2)`` nested lists), ``elites`` (per
        drawn elite: ``index``, ``objective``, ``log_likelihood``, ``valid``,
        ``mode`` (or None), ``code``, ``solution``, ``states`` ``(T, 2)``),
        ``searches`` and ``background`` (see the module docstring).
    """
    searches = _searches(run)
    searched = {i for s in searches for i in s["indices"]}
    data = run.archive.data()
    chosen = _chosen_elites(run, searched)
    seeds = data.get("rollout_seed")
    rollouts = resimulate(
        run.environment,
        data["solution"][chosen],
        None if seeds is None else seeds[chosen],
    )
    states = list(rollouts.states)
    modes = run.environment.modes(rollouts.states) if len(chosen) else None
    demos = run.demos if run.demos is not None else run.environment.demos()
    demo_states = [np.asarray(d)[:, :2] for d in demos]
    return {
        "name": run.config.name,
        "summary": _summary_rows(run.summary),
        "score_label": run.encoder.score_label,
        "total_elites": len(data["index"]),
        "demos": [_rounded(d) for d in demo_states],
        "elites": {
            "index": data["index"][chosen].astype(int).tolist(),
            "objective": _rounded(data["objective"][chosen]),
            "log_likelihood": _rounded(data["log_likelihood"][chosen]),
            "valid": data["valid"][chosen].astype(bool).tolist(),
            "mode": None if modes is None else np.asarray(modes, str).tolist(),
            "code": _rounded(data["measures"][chosen]),
            "solution": _rounded(data["solution"][chosen]),
            "states": [_rounded(s[:, :2]) for s in states],
        },
        "searches": searches,
        "background": _background(run, states + demo_states),
    }


def _script_json(value: Any) -> str:
    """JSON that cannot end the ``<script>`` element holding it (``</script>``,
    ``<!--``): every ``<``, ``>`` and ``&`` escaped."""
    text = json.dumps(value, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def report_html(run: RunLike) -> str:
    """The report of ``run`` as one HTML document (see the module docstring).

    Raises:
        ModuleNotFoundError: plotly is not installed (``lfbd[report]``).
    """
    try:
        from plotly.offline import get_plotlyjs
    except ModuleNotFoundError as error:
        raise ModuleNotFoundError(
            "lfbd report needs plotly: pip install 'lfbd[report]'"
        ) from error
    template = (
        resources.files("lfbd.views").joinpath("report_template.html").read_text()
    )
    parts = {
        "PLOTLY_JS": get_plotlyjs().replace("</script", "<\\/script"),
        "DATA": _script_json(report_data(run)),
        "TITLE": html.escape(run.config.name, quote=True),
    }
    # One pass over the template: what is filled in is never searched again.
    return re.sub(r"\{\{([A-Z_]+)\}\}", lambda m: parts[m.group(1)], template)


def write_report(run: RunLike, path: str | Path | None = None) -> Path:
    """Writes `report_html()` to ``path`` (default
    ``report.html`` in the run's folder: ``RunLayout.report``) and returns it.

    Raises:
        ValueError: No ``path`` and the run has no folder.
    """
    if path is None:
        if run.path is None:
            raise ValueError("This run has no folder: pass the report's path.")
        path = RunLayout(run.path).report
    path = Path(path)
    atomic_write_text(path, report_html(run))
    return path
