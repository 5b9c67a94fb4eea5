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

A run of more than `SAMPLE_SIZE` elites shows a seeded sample of them that keeps the
archive's make-up: drawn stratum by stratum (valid or not × a tenth of the
likelihood range's elites), each stratum in proportion to its share of the archive,
uniformly within it, so the modes keep their shares too. The first `SEARCH_DRAWN`
results of each search (its ranking) are drawn *in addition*, marked, and never
replace sampled elites: the page's size and make-up are the same whatever was
searched.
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

from lfbd.errors import LfbdError, MissingExtraError
from lfbd.store._layout import RunLayout
from lfbd.store._run_files import read_search_results
from lfbd.utils._atomic import atomic_write_text
from lfbd.views._run_like import RunLike, resimulate


class ReportError(LfbdError, ValueError):
    """A file of the run folder cannot go into the report; the message names it."""


#: Elites drawn as the archive's sample; every one's trajectory is in the file (a
#: planning elite: 50 states, about 1 kB of JSON).
SAMPLE_SIZE = 1000

#: Of each search, its first this many results (the search's own ranking) are drawn in
#: addition to the sample and listed in its table; the CSV holds them all.
SEARCH_DRAWN = 100

#: Likelihood strata of the sample: each holds a tenth of the archive's elites.
_LIKELIHOOD_STRATA = 10

#: Digits kept of a state coordinate (the file's size, not the picture).
_DIGITS = 4


def _rounded(array: np.ndarray) -> Any:
    """Finite floats rounded for JSON; NaN and infinities as None."""
    array = np.round(np.asarray(array, dtype=np.float64), _DIGITS)
    values = array.astype(object)
    values[~np.isfinite(array)] = None
    return values.tolist()


def stratified_sample(
    valid: np.ndarray, log_likelihood: np.ndarray, size: int, seed: int = 0
) -> np.ndarray:
    """A seeded sample of ``size`` positions that keeps the make-up of the whole.

    Args:
        valid: ``(n,)`` booleans.
        log_likelihood: ``(n,)`` floats (NaN allowed: its own stratum).
        size: How many to draw; all ``n`` positions when ``size >= n``.
        seed: The sample's seed.

    Returns:
        ``(min(size, n),)`` sorted positions. Each stratum (valid or not × likelihood
        decile) gets its share of ``size`` by largest remainder and is sampled
        uniformly without replacement.
    """
    count = len(valid)
    if size >= count:
        return np.arange(count)
    likelihood = np.asarray(log_likelihood, dtype=np.float64)
    finite = np.isfinite(likelihood)
    ranks = np.zeros(count, dtype=np.int64)
    order = np.argsort(np.where(finite, likelihood, np.inf), kind="stable")
    ranks[order] = np.arange(count)
    decile = np.where(
        finite,
        ranks * _LIKELIHOOD_STRATA // max(int(finite.sum()), 1),
        _LIKELIHOOD_STRATA,
    )
    stratum = decile * 2 + np.asarray(valid, dtype=bool)
    labels, members = np.unique(stratum, return_counts=True)
    exact = members * size / count
    shares = np.floor(exact).astype(np.int64)
    remainder = size - int(shares.sum())
    shares[np.argsort(shares - exact, kind="stable")[:remainder]] += 1
    rng = np.random.default_rng(seed)
    drawn = [
        rng.choice(np.flatnonzero(stratum == label), share, replace=False)
        for label, share in zip(labels, shares, strict=True)
    ]
    return np.sort(np.concatenate(drawn))


def _chosen_elites(
    run: RunLike, searches: list[dict[str, Any]]
) -> tuple[np.ndarray, np.ndarray]:
    """Positions in ``archive.data()`` of the drawn elites, and which are sampled.

    Returns:
        ``(positions, sampled)``: ``(d,)`` sorted positions (the `stratified_sample`
        and the searches' drawn results) and ``(d,)`` booleans, True for the sample.
    """
    data = run.archive.data(["index", "valid", "log_likelihood"])
    sample = stratified_sample(data["valid"], data["log_likelihood"], SAMPLE_SIZE)
    searched = [i for s in searches for i in s["indices"]]
    found = np.flatnonzero(np.isin(data["index"], searched))
    positions = np.union1d(sample, found)
    return positions, np.isin(positions, sample)


def _searches(run: RunLike) -> list[dict[str, Any]]:
    """The run folder's search results: per search its ``name``, its ``total``
    number of results, and the archive ``indices`` and table ``rows`` of its first
    `SEARCH_DRAWN` (its ranking's best)."""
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
        drawn = frame.iloc[:SEARCH_DRAWN]
        hidden = ("solution_", "measures_")  # in the details of a hovered elite
        shown = [str(c) for c in frame.columns if not str(c).startswith(hidden)]
        table = drawn[shown].round(_DIGITS).replace([np.inf, -np.inf], np.nan)
        rows = table.astype(object).where(table.notna(), None)
        results.append(
            {
                "name": path.stem,
                "total": len(frame),
                "indices": drawn["index"].tolist(),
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
        ``total_elites``, ``valid_share`` (of the whole archive), ``demos``
        (``(k, T, 2)`` nested lists), ``state_labels`` (the two axes' titles),
        ``elites`` (per drawn elite: ``index``,
        ``sampled`` (in the archive's sample, or drawn only as a search result),
        ``objective``, ``log_likelihood``, ``valid``, ``mode`` (or None),
        ``code``, ``solution``, ``states`` ``(T, 2)``),
        ``searches`` and ``background`` (see the module docstring).
    """
    searches = _searches(run)
    data = run.archive.data()
    chosen, sampled = _chosen_elites(run, searches)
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
        "valid_share": float(np.mean(data["valid"])) if len(data["valid"]) else 0.0,
        "demos": [_rounded(d) for d in demo_states],
        "state_labels": [run.environment.state_label(i) for i in (0, 1)],
        "elites": {
            "index": data["index"][chosen].astype(int).tolist(),
            "sampled": sampled.tolist(),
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
        MissingExtraError: plotly is not installed (``pip install 'lfbd[report]'``).
    """
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:
        raise MissingExtraError("lfbd report", "plotly", "report") from None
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
