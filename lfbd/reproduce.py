"""The paper's findings as checks that can fail: ``lfbd reproduce``.

A `Finding` is one claim of the paper (a table, a figure, a
section), the runs it needs (cells of one sweep, so finished runs are reused as ``lfbd
ablate`` reuses them) and a check that reads those runs and says whether the claim
holds, with the paper's figure and ours side by side. The thresholds sit in each check,
beside the claim.

`reproduce()` runs the needed runs and writes
``DIR/findings.json`` (a list of ``{"id", "claim", "source", "holds", "paper", "ours",
"runs"}``) and ``DIR/report.md`` with ``DIR/findings.png`` (the archive sizes compared);
each record also says its ``"budget"`` (``"quick"`` or ``"paper"``). ``quick=True``
runs small budgets (minutes on a 2-core machine) and checks only the findings whose
direction already holds there (`Finding.quick`); the
others are reported as not checked.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lfbd import plugins
from lfbd.ablation import Sweep, plan, run_sweep
from lfbd.results import Run
from lfbd.run_folder import load_run
from lfbd.trajectories import resample

__all__ = [
    "FINDINGS",
    "Finding",
    "RunSet",
    "findings_markdown",
    "four_mode_demos",
    "reproduce",
]

#: Budgets of ``--quick``: the same experiments, a fifth of the paper's evaluations
#: for planning, an eighth for the highway.
QUICK_PLANNING = {"evaluations": 20_000, "initial_samples": 5_000}
QUICK_HIGHWAY = {"evaluations": 60_000, "initial_samples": 10_000}
#: The highway runs here skip the shipped configs' final re-check of every elite in
#: highway-env (F3 reads archive sizes; the twin and highway-env agree elite for
#: elite): 30 s a run instead of up to 14 min. ``lfbd ablate highway-encodings``
#: runs the re-check.
NO_RECHECK: dict[str, Any] = {"constraints": []}
PAPER_PROFILE = {"archive": {"name": "cvt", "centroids": 10_000}}
#: The demonstration sets of the planning and highway experiments.
SIDES = ("multimodal", "upper", "lower")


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
            with path.open("wb") as handle:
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
    (JSON-ready), and a note for the report (an explanation where it does not)."""

    holds: bool
    paper: Any
    ours: Any
    note: str = ""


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


def _mean_std(values: np.ndarray) -> str:
    return f"{np.mean(values):.0f} ± {np.std(values):.0f}"


def _sides(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """``(labels, log_likelihood)`` of a run's valid elites, in archive order."""
    data = run.archive.data()
    valid = data["valid"].astype(bool)
    labels = run.environment.modes(run.valid_trajectories())
    return np.asarray(labels), data["log_likelihood"][valid]


# -- the checks ------------------------------------------------------------------


def _f1(runs: RunSet) -> Outcome:
    total = {s: runs.column(f"planning-{s}", "total_solutions") for s in SIDES}
    # larger than either single-mode archive in every seed
    larger = bool(
        np.all(total["multimodal"] > np.maximum(total["upper"], total["lower"]))
    )
    labels, _ = _sides(runs.run("planning-multimodal"))
    per_side = {side: int(np.sum(labels == side)) for side in ("above", "below")}
    both = min(per_side.values()) >= 50  # a real share on each side, not a stray few
    return Outcome(
        larger and both,
        {"multimodal": "7703 ± 20", "upper": "2329 ± 47", "lower": "3920 ± 29"},
        {
            **{s: _mean_std(v) for s, v in total.items()},
            "multimodal valid by side (seed 0)": per_side,
        },
    )


def _f2(runs: RunSet) -> Outcome:
    ours, holds = {}, True
    for demos, seen, unseen in (
        ("upper", "above", "below"),
        ("lower", "below", "above"),
    ):
        labels, likelihood = _sides(runs.run(f"planning-{demos}"))
        n_unseen = int(np.sum(labels == unseen))
        seen_ll = float(np.median(likelihood[labels == seen]))
        unseen_ll = float(np.median(likelihood[labels == unseen])) if n_unseen else None
        holds &= n_unseen > 0 and unseen_ll is not None and unseen_ll < seen_ll
        ours[demos] = {
            f"valid {unseen} (unseen)": n_unseen,
            f"median log-likelihood {seen}": round(seen_ll, 2),
            f"median log-likelihood {unseen}": None
            if unseen_ll is None
            else round(unseen_ll, 2),
        }
    return Outcome(
        holds, "valid elites on the unseen side, less likely (Fig. 6 D/E)", ours
    )


def _informative(run: Run) -> tuple[bool, dict[str, Any]]:
    """Whether a likelihood-coded run's likelihood dimension carries information:
    valid elites in at least 5 of its bins, not every valid elite less likely than
    every demonstration, and the likeliest tenth nearer the demonstrations than the
    median valid elite."""
    from lfbd.analysis import analyse

    data = run.archive.data()
    valid = data["valid"].astype(bool)
    bins = np.unique(data["measures"][valid, -1]).size
    analysis = analyse(run)
    beyond = analysis["beyond_demonstrations"] / max(analysis["valid_elites"], 1)
    coverage = analysis["coverage"]
    likeliest = coverage["likeliest_nearest_demo_mean"]
    median = coverage["valid_nearest_demo_median"]
    figures = {
        "bins with valid elites": bins,
        "beyond the demonstrations": f"{beyond:.1%}",
        "likeliest tenth / median valid elite, distance to a demo (m)": (
            f"{likeliest:.2f} / {median:.2f}"
        ),
    }
    return bins >= 5 and beyond < 1 and likeliest < median, figures


def _f3(runs: RunSet) -> Outcome:
    ours: dict[str, Any] = {}
    holds = True
    for side in SIDES:
        plain = runs.column(f"highway-{side}", "total_solutions")
        more = runs.column(f"highway-{side}-likelihood", "total_solutions")
        holds &= bool(np.all(more > plain))  # every seed
        ours[f"highway {side}"] = f"{_mean_std(plain)} -> {_mean_std(more)}"
        informative, figures = _informative(runs.run(f"highway-{side}-likelihood"))
        holds &= informative
        ours[f"highway {side}, + likelihood (seed 0)"] = figures
    if not runs.quick:  # the paper profile's 10^4 CVT centroids take 21 s a run
        plain = runs.column("planning-multimodal-paper", "total_solutions")
        more = runs.column("planning-multimodal-likelihood-paper", "total_solutions")
        holds &= bool(np.all(more <= plain))  # does not enlarge
        ours["planning multimodal (paper profile)"] = (
            f"{_mean_std(plain)} -> {_mean_std(more)}"
        )
    paper = {
        "highway multimodal": "3900 -> 4781",
        "highway upper": "1657 -> 1919",
        "highway lower": "1187 -> 1237",
        "planning multimodal": "7703 -> 3810",
    }
    note = (
        "Quick: the planning half (the paper profile) is checked at the paper's "
        "budget only."
        if runs.quick
        else ""
    )
    return Outcome(holds, paper, ours, note)


def _f4(runs: RunSet) -> Outcome:
    totals = {
        k: runs.column(f"gmm-{k}", "total_solutions") for k in ("K20", "K10", "K5")
    }
    holds = bool(
        np.all(totals["K20"] > totals["K10"]) and np.all(totals["K10"] > totals["K5"])
    )
    return Outcome(
        holds,
        {"K20": "3810 ± 16", "K10": "1163", "K5": "120"},
        {k: _mean_std(v) for k, v in totals.items()},
    )


def _f5(runs: RunSet) -> Outcome:
    from lfbd import search
    from lfbd.analysis import demo_distances
    from lfbd.envs import PlanningEnvironment
    from lfbd.trajectories import resample

    run = runs.run("planning-multimodal")
    valid_there = search.by_constraint(run, "planning-second-obstacle")
    held_out = PlanningEnvironment(demo_seed=123, n_demos_per_side=3).demos()
    valid = resample(run.valid_trajectories())
    closer = []
    for demo in held_out:
        query = resample([demo])[0]
        found = search.closest_to_demo(run, demo, n=5)
        closest = demo_distances(query, resample(search.trajectories(run, found)))
        median = float(np.median(demo_distances(query, valid)))
        closer.append(float(np.mean(closest)) < median)
    return Outcome(
        len(valid_there) > 0 and all(closer),
        {"second obstacle valid": 1738},
        {
            "second obstacle valid (seed 0)": len(valid_there),
            "held-out demos whose 5 matches beat the median valid elite": (
                f"{sum(closer)} of {len(closer)}"
            ),
        },
    )


def _f6(runs: RunSet) -> Outcome:
    from lfbd_vae.baselines import gmr_baseline, vae_generator

    run = runs.run("planning-multimodal")
    gmr, _ = gmr_baseline(run)
    vae, _ = vae_generator(run, run.valid_trajectories(), samples=500)

    def evenness(shares: dict[str, float] | None) -> float:
        """The smaller mode's share (0.5: perfectly even)."""
        return min(shares.values()) if shares and len(shares) > 1 else 0.0

    demo_even = evenness(vae["demonstrations"]["mode_share"])
    archive_even = evenness(vae["archive"]["mode_share"])
    archive_itself = evenness(vae["archive_itself"]["mode_share"])
    mean_invalid = gmr["all"]["valid"] is False
    per_mode_valid = all(
        gmr[f"mode {side}"]["valid"] is True for side in ("above", "below")
    )
    codes = {k: vae[k]["distinct_codes"] for k in ("demonstrations", "archive")}
    note = ""
    if demo_even >= archive_even:
        note = (
            "The VAE half does not hold here: each generator keeps its training "
            f"set's balance (the demonstrations 50/50, the archive itself "
            f"{1 - archive_itself:.0%}/{archive_itself:.0%}); by distinct top-m codes "
            f"in 500 samples the archive-trained generator is the more diverse "
            f"({codes['archive']} against {codes['demonstrations']})."
        )
    return Outcome(
        mean_invalid and per_mode_valid and demo_even < archive_even,
        "GMR mean-seeking (Fig. 11); the demo-trained VAE less even (Fig. 7)",
        {
            "GMR mean path valid: all demos / above / below": (
                f"{gmr['all']['valid']} / {gmr['mode above']['valid']} / "
                f"{gmr['mode below']['valid']}"
            ),
            "VAE samples, smaller mode's share: demo-trained / archive-trained": (
                f"{demo_even:.2f} / {archive_even:.2f}"
            ),
            "VAE samples, distinct top-m codes: demo-trained / archive-trained": (
                f"{codes['demonstrations']} / {codes['archive']}"
            ),
        },
        note=note
        or "The GAN of Fig. 12 (23 000 steps) is `lfbd baselines RUN`; not run here.",
    )


def _f7(runs: RunSet) -> Outcome:
    valid_toy = runs.column("franka-workspace", "valid_solutions")
    # the constraint is named after the arm's environment (``constraints.franka``)
    on_both = runs.column(
        "franka-workspace",
        runs.metric("franka-workspace", "constraints.", ".valid_in_both"),
    )
    share = on_both / np.maximum(valid_toy, 1)
    return Outcome(
        bool(np.all(share >= 0.25)),  # "a substantial share": at least a quarter
        "5978 of 9076 elites valid on the arm (66 %)",
        f"{_mean_std(on_both)} of {_mean_std(valid_toy)} toy-valid elites valid on "
        f"the arm ({np.mean(share):.0%})",
    )


#: Where early and late demonstrations of one side cross (x = 0, |y| = amplitude).
CROSSING_BAND = (2.0, 3.6)


def _y_where_x_is_zero(paths: np.ndarray) -> np.ndarray:
    """``(n,)`` y where each ``(n, L, 2)`` path crosses x = 0, linearly
    interpolated; NaN for paths that do not move strictly forward in x or never
    reach x = 0."""
    x, y = paths[..., 0], paths[..., 1]
    forward = np.all(np.diff(x, axis=1) > 0, axis=1) & (x[:, 0] < 0) & (x[:, -1] >= 0)
    after = np.argmax(x >= 0, axis=1).clip(1)  # first point at or past x = 0
    rows = np.arange(len(paths))
    x0, x1 = x[rows, after - 1], x[rows, after]
    y0, y1 = y[rows, after - 1], y[rows, after]
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = y0 + (0.0 - x0) * (y1 - y0) / (x1 - x0)
    return np.where(forward, crossing, np.nan)


def _f8(runs: RunSet) -> Outcome:
    run = runs.run("four-modes")
    data = run.archive.data()
    likelihood = data["log_likelihood"][data["valid"].astype(bool)]
    at_zero = _y_where_x_is_zero(resample(run.valid_trajectories()))
    through = (np.abs(at_zero) >= CROSSING_BAND[0]) & (
        np.abs(at_zero) <= CROSSING_BAND[1]
    )
    between = np.isfinite(at_zero) & ~through
    a, b = float(np.median(likelihood[through])), float(np.median(likelihood[between]))
    return Outcome(
        a > b,
        "paths through the modes' intersections the likeliest (Fig. 17 C)",
        {
            "median log-likelihood, through the crossings": round(a, 2),
            "median log-likelihood, elsewhere at x = 0": round(b, 2),
            "elites through / elsewhere": f"{through.sum()} / {between.sum()}",
        },
    )


#: Table 1's wall times (s) of the planning rows.
TABLE_1 = {"multimodal": 229.0, "upper": 153.0, "lower": 147.0}


def _f9(runs: RunSet) -> Outcome:
    ratios = {
        side: float(
            TABLE_1[side] / np.mean(runs.column(f"planning-{side}", "wall_time_s"))
        )
        for side in SIDES
    }
    return Outcome(
        all(r > 1 for r in ratios.values()),  # faster than the paper's machine
        {side: f"{t:.0f} s" for side, t in TABLE_1.items()},
        {side: f"{r:.0f}x faster" for side, r in ratios.items()},
        note="Ratios of wall times on different machines (the paper's: 6 cores).",
    )


CELLS: tuple[Cell, ...] = (
    *(
        Cell(f"planning-{s}", f"planning-{s}", quick_settings=QUICK_PLANNING)
        for s in SIDES
    ),
    *(
        Cell(f"planning-{s}-paper", f"planning-{s}", PAPER_PROFILE, QUICK_PLANNING)
        for s in ("multimodal", "multimodal-likelihood")
    ),
    *(
        Cell(f"highway-{s}", f"highway-{s}", NO_RECHECK, QUICK_HIGHWAY)
        for s in (*SIDES, *(f"{x}-likelihood" for x in SIDES))
    ),
    *(
        Cell(
            f"gmm-{label}",
            "planning-multimodal-likelihood",
            {"encoder.n_components": k, "encoder.m": m},
            QUICK_PLANNING,
        )
        for label, k, m in (("K20", 20, 6), ("K10", 10, 6), ("K5", 5, 3))
    ),
    Cell("franka-workspace", "planning-franka-workspace", seeds=(0,)),
    # App. A.7: the planning task with the four-mode demonstrations.
    Cell(
        "four-modes",
        "planning-multimodal",
        quick_settings=QUICK_PLANNING,
        seeds=(0,),
        demos=lambda: four_mode_demos(),
    ),
)

FINDINGS: tuple[Finding, ...] = (
    Finding(
        "F1",
        "Multimodal demonstrations give a larger archive than either single-mode set, "
        "with valid elites on both sides.",
        "Table 2",
        ("planning-multimodal", "planning-upper", "planning-lower"),
        _f1,
    ),
    Finding(
        "F2",
        "Single-mode demonstrations still yield valid elites on the unseen side, less "
        "likely than the seen side's.",
        "Sec. 4.1, Fig. 6 D/E",
        ("planning-upper", "planning-lower"),
        _f2,
    ),
    Finding(
        "F3",
        "On the highway the likelihood dimension enlarges the archive (and carries "
        "information: its bins fill, the likeliest elites are the most "
        "demonstration-like); on planning it does not.",
        "Table 3, App. A.5.1",
        (
            *(f"highway-{s}" for s in SIDES),
            *(f"highway-{s}-likelihood" for s in SIDES),
        ),
        _f3,
        needs=(("environments", "highway"),),
        full_cells=(
            "planning-multimodal-paper",
            "planning-multimodal-likelihood-paper",
        ),
    ),
    Finding(
        "F4",
        "Fewer mixture components give a smaller archive.",
        "App. A.5.2",
        ("gmm-K20", "gmm-K10", "gmm-K5"),
        _f4,
    ),
    Finding(
        "F5",
        "A second obstacle leaves a non-empty valid subset, and the elites closest to "
        "a held-out demonstration are closer to it than the median valid elite.",
        "Sec. 5, Fig. 10",
        ("planning-multimodal",),
        _f5,
    ),
    Finding(
        "F6",
        "GMR on multimodal demonstrations predicts an invalid mean path and a valid "
        "one per mode; a VAE generator trained on the demonstrations covers the "
        "modes less evenly than one trained on the archive.",
        "App. A.2.1 (Fig. 11), Sec. 5 (Fig. 7)",
        ("planning-multimodal",),
        _f6,
        quick=False,
        needs=(("encoders", "vae"),),
    ),
    Finding(
        "F7",
        "An archive trained on the toy transfers: a substantial share of its valid "
        "elites is valid on the arm.",
        "App. A.6",
        ("franka-workspace",),
        _f7,
        quick=False,
        needs=(("environments", "franka"),),
    ),
    Finding(
        "F8",
        "With four-mode demonstrations, paths through the modes' intersections are "
        "more likely than paths elsewhere between the modes.",
        "App. A.7, Fig. 17",
        ("four-modes",),
        _f8,
    ),
    Finding(
        "F9",
        "Training time per experiment against Table 1, as ratios.",
        "Table 1",
        tuple(f"planning-{s}" for s in SIDES),
        _f9,
        quick=False,  # the quick runs' budget is not the paper's
    ),
)


# -- the run ---------------------------------------------------------------------


def four_mode_demos(n_states: int = 50) -> dict[str, np.ndarray]:
    """App. A.7's 12 demonstrations in four modes: sine paths above / below the
    obstacle, bulging early or late, three amplitudes each (as the "your own
    demonstrations" tutorial makes them): ``name -> (n_states, 2)``."""
    t = np.linspace(0.0, 1.0, n_states)
    demos = {}
    for side, side_name in ((1, "above"), (-1, "below")):
        for skew, when in ((0.6, "early"), (-0.6, "late")):
            for i, amplitude in enumerate((2.2, 2.8, 3.4)):
                y = (
                    side
                    * amplitude
                    * np.sin(np.pi * t)
                    * (1 + skew * np.cos(np.pi * t))
                )
                demos[f"{side_name}-{when}_{i}"] = np.stack([-4 + 8 * t, y], axis=1)
    return demos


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
    cells = [c for c in CELLS if c.label in labels]
    root.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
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
        tables.append(
            run_sweep(
                sweep, out=folder, parallel=parallel, ray_address=ray_address, log=log
            )
        )
        for planned in plan(sweep, folder):
            folders[(planned.label, planned.seed)] = planned.path
    results = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    runs = RunSet(results, folders, quick=quick)
    records = []
    for finding in findings:
        record: dict[str, Any] = {
            "id": finding.id,
            "claim": finding.claim,
            "source": finding.source,
            "budget": "quick" if quick else "paper",
        }
        missing = _missing(finding)
        if missing:
            record.update(holds=None, checked=False, why=f"needs {', '.join(missing)}")
        elif quick and not finding.quick:
            record.update(
                holds=None,
                checked=False,
                why="its direction needs the paper's budget: run without --quick",
            )
        else:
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
            record["runs"] = [  # relative to the output folder, which may move
                os.path.relpath(path, root)
                for path in runs.paths(finding.cells_for(quick))
            ]
        records.append(record)
        state = {True: "holds", False: "DOES NOT HOLD", None: "not checked"}
        log(f"{finding.id} {state[record['holds']]}: {finding.claim}")
    (root / "findings.json").write_text(json.dumps(records, indent=2, default=str))
    report = _report(records, quick=quick, seconds=time.perf_counter() - started)
    if _figure(runs, root / "findings.png"):
        report += "\n![Archive sizes, ours and the paper's](findings.png)\n"
    (root / "report.md").write_text(report)
    return records


def _plain(value: Any) -> str:
    """A finding's figures as text: ``key: value; ...`` for dicts, nested alike."""
    if isinstance(value, dict):
        return "; ".join(f"{k}: {_plain(v)}" for k, v in value.items())
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def findings_markdown(records: list[dict[str, Any]], *, level: int = 2) -> str:
    """Markdown of ``findings.json`` records: a table of every finding (whether it
    holds), then one section per checked finding with the paper's figures and ours.

    Args:
        records: As `reproduce()` returns them.
        level: Heading level of the sections (2: ``##``).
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
        ),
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
    return "\n".join(lines) + "\n"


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

    matplotlib.use("Agg")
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
    fig.savefig(path, dpi=110)
    plt.close(fig)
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
