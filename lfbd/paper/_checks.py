"""The paper's claims as checks that can fail: the cells it ran and its nine findings.

Each [`Finding`][lfbd.paper.Finding] of `FINDINGS` names the claim, where the
paper makes it, the `CELLS` it reads and its check, a function of the finished runs
([`RunSet`][lfbd.paper._findings.RunSet]) that returns an
[`Outcome`][lfbd.paper._findings.Outcome]. The thresholds sit in each check, beside
the claim.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lfbd._run import Run
from lfbd.paper._findings import Cell, Finding, Outcome, RunSet
from lfbd.trajectories import resample
from lfbd.utils._atomic import save_figure

#: Budgets of ``--quick``: the same experiments, a fifth of the paper's evaluations
#: for planning, an eighth for the highway.
QUICK_PLANNING = {"evaluations": 20_000, "initial_samples": 5_000}
QUICK_HIGHWAY = {"evaluations": 60_000, "initial_samples": 10_000}
#: The quick highway runs skip the shipped configs' final re-check in highway-env
#: (every valid elite and a sample of 2000 others: minutes a run). At the paper's
#: budget they run it, as the shipped configs do, and F3 holds only if highway-env
#: confirmed the twin's validity in every run.
NO_RECHECK: dict[str, Any] = {"constraints": []}
PAPER_PROFILE = {"archive": {"name": "cvt", "centroids": 10_000}}
#: The demonstration sets of the planning and highway experiments.
SIDES = ("multimodal", "upper", "lower")
#: F3's highway cells: each demonstration set, top-6 codes and + likelihood.
HIGHWAY_CELLS = (
    *(f"highway-{s}" for s in SIDES),
    *(f"highway-{s}-likelihood" for s in SIDES),
)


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
    from lfbd.views._analysis import analyse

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


def recheck_figures(runs: RunSet, label: str) -> dict[str, Any] | None:
    """What the sampled re-check in the real simulator (the ``recheck`` config key)
    found in a cell's runs: ``elites`` re-simulated and ``disagreements`` (elites
    valid in one simulator only), summed over the seeds, and ``bound``, the largest
    95 % bound on the share of the unchecked elites that would disagree; None where
    its runs ran no sampled re-check (other constraints are not re-checks)."""
    try:
        column = runs.metric(label, "constraints.", ".disagreement_bound_95")
    except LookupError:
        return None
    prefix = column.removesuffix("disagreement_bound_95")
    return {
        "elites": int(runs.column(label, f"{prefix}elites").sum()),
        "disagreements": int(runs.column(label, f"{prefix}disagreements").sum()),
        "bound": float(runs.column(label, column).max()),
    }


def _recheck_line(figures: dict[str, Any] | None) -> str:
    if figures is None:
        return "not re-checked"
    return (
        f"{figures['disagreements']:,} disagreements in {figures['elites']:,} elites "
        f"re-simulated; at most {100 * figures['bound']:.2g} % of the unchecked (95 %)"
    )


def _f3(runs: RunSet) -> Outcome:
    ours: dict[str, Any] = {}
    holds = True
    if not runs.quick:  # the shipped configs' re-check in highway-env
        rechecks = {label: recheck_figures(runs, label) for label in HIGHWAY_CELLS}
        holds &= all(
            f is not None and not f["disagreements"] for f in rechecks.values()
        )
        ours["validity re-checked in highway-env (every seed)"] = {
            label: _recheck_line(f) for label, f in rechecks.items()
        }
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
        "Quick: the planning half (the paper profile) and the re-check in "
        "highway-env are checked at the paper's budget only."
        if runs.quick
        else "Validity is the twin's, re-checked in highway-env: every valid elite "
        "and a sample of the others."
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
    from lfbd.envs import PlanningEnvironment
    from lfbd.trajectories import resample
    from lfbd.views import search
    from lfbd.views._analysis import demo_distances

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
    ours = {
        "second obstacle valid (seed 0)": f"{len(valid_there)} of {len(run.archive)}"
    }
    if runs.finished("planning-multimodal-paper"):  # the paper profile too
        paper_run = runs.run("planning-multimodal-paper")
        there = search.by_constraint(paper_run, "planning-second-obstacle")
        ours["second obstacle valid, paper profile (seed 0)"] = (
            f"{len(there)} of {len(paper_run.archive)}"
        )
    ours["held-out demos whose 5 matches beat the median valid elite"] = (
        f"{sum(closer)} of {len(closer)}"
    )
    return Outcome(
        len(valid_there) > 0 and all(closer),
        {"second obstacle valid": "1738 (of the paper's 7703)"},
        ours,
    )


#: F6: "generates samples from certain modes only" (Sec. 5, Fig. 7 A): the smaller
#: mode keeps less than this share of the demo-trained generator's samples.
MODE_COLLAPSE_SHARE = 0.1


def _f6(runs: RunSet) -> Outcome:
    from lfbd_vae.baselines import gmr_baseline, vae_generator

    run = runs.run("planning-multimodal")
    gmr, _ = gmr_baseline(run)
    # Fig. 7: 1000 samples of each generator, 30 000 training steps.
    vae, samples = vae_generator(run, run.valid_trajectories(), samples=1000)

    def smaller_mode(shares: dict[str, float] | None) -> float:
        """The smaller mode's share (0.5: even; 0: one mode only)."""
        return min(shares.values()) if shares and len(shares) > 1 else 0.0

    demo, archive = vae["demonstrations"], vae["archive"]
    mean_invalid = gmr["all"]["valid"] is False
    per_mode_valid = all(
        gmr[f"mode {side}"]["valid"] is True for side in ("above", "below")
    )
    # Fig. 7 E: the archive-trained VAE's encoder gives its samples more unique
    # encodings than the demo-trained one's.
    unique = (demo["unique_encodings"], archive["unique_encodings"])
    more_unique = unique[0] < unique[1]
    collapsed = smaller_mode(demo["mode_share"]) < MODE_COLLAPSE_SHARE
    parts = {
        "GMR mean-seeking, valid per mode (Fig. 11)": mean_invalid and per_mode_valid,
        "fewer unique encodings from the demo-trained VAE (Fig. 7 E)": more_unique,
        "the demo-trained VAE samples certain modes only (Fig. 7 A)": collapsed,
    }
    failed = [part for part, held in parts.items() if not held]
    note = (
        "Does not reproduce: " + "; ".join(failed) + ". "
        if failed
        else "All three parts reproduce. "
    )
    if not collapsed:
        note += (
            "The demo-trained generator keeps both modes "
            f"({smaller_mode(demo['mode_share']):.0%} of its samples in the smaller "
            f"one; threshold {MODE_COLLAPSE_SHARE:.0%}), so its collapse is in the "
            "encodings, not in the modes. "
        )
    note += "The GAN of Fig. 12 (23 000 steps) is `lfbd baselines RUN`; not run here."
    return Outcome(
        not failed,
        {
            "GMR mean path": "invalid (into the obstacle); per mode: valid",
            "unique encodings, demo-trained vs archive-trained": "fewer vs more",
            "demo-trained samples": "from certain modes only",
        },
        {
            "GMR mean path valid: all demos / above / below": (
                f"{gmr['all']['valid']} / {gmr['mode above']['valid']} / "
                f"{gmr['mode below']['valid']}"
            ),
            "unique encodings of 1000 samples, demo-trained / archive-trained": (
                f"{unique[0]} / {unique[1]}"
            ),
            "active latent dimensions, demo-trained / archive-trained": (
                f"{demo['active_dims']} / {archive['active_dims']}"
            ),
            "smaller mode's share of the samples, demo-trained / archive-trained": (
                f"{smaller_mode(demo['mode_share']):.2f} / "
                f"{smaller_mode(archive['mode_share']):.2f}"
            ),
            "distinct top-m codes of the samples, demo-trained / archive-trained": (
                f"{demo['distinct_codes']} / {archive['distinct_codes']}"
            ),
        },
        note=note,
        draw=lambda path: _vae_figure(run, samples, vae, path),
    )


def _vae_figure(
    run: Run, samples: dict[str, np.ndarray], vae: dict[str, Any], path: Path
) -> None:
    """F6's figure, Fig. 7 A/C/E side by side: each generator's ``(n, P, 2)``
    samples coloured by mode, and the unique encodings of both."""
    import matplotlib

    from lfbd.utils._matplotlib_backend import backend

    matplotlib.use(backend())
    import matplotlib.pyplot as plt

    from lfbd.trajectories import TrajectoryBatch
    from lfbd.views._plots import label_state_axes

    env = run.environment
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    trained = {"demonstrations": "the demonstrations", "archive": "the archive"}
    for ax, (key, what) in zip(axes[:2], trained.items(), strict=False):
        drawn = samples[key][:300]
        modes = env.modes(TrajectoryBatch.from_array(drawn))
        env.plot_background(ax)
        names = sorted(set(np.asarray(modes).tolist())) if modes is not None else []
        for i, name in enumerate(names or [None]):
            chosen = drawn if name is None else drawn[np.asarray(modes) == name]
            for j, path_states in enumerate(chosen):
                ax.plot(
                    *path_states[:, :2].T,
                    lw=0.5,
                    alpha=0.5,
                    color=f"C{i}",
                    label=f"{name} ({len(chosen)})" if j == 0 and name else None,
                )
        label_state_axes(ax, env)
        ax.set_aspect("equal")
        if names:
            ax.legend(title="mode", fontsize=8, loc="lower right")
        ax.set_title(
            f"{'AB'[key == 'archive']}. VAE trained on {what}: {len(drawn)} samples"
        )
    keys = list(trained)
    x = np.arange(2)
    axes[2].bar(
        x - 0.2,
        [vae[k]["unique_encodings"] for k in keys],
        0.4,
        label="unique encodings (own encoder)",
    )
    axes[2].bar(
        x + 0.2,
        [vae[k]["distinct_codes"] for k in keys],
        0.4,
        label="distinct top-m codes",
    )
    axes[2].set_xticks(x, ["demo-trained", "archive-trained"])
    axes[2].set_ylabel(f"of {vae['archive']['n']} samples")
    axes[2].legend(fontsize=8)
    axes[2].set_title("C. unique encodings of each VAE's samples (Fig. 7 E)")
    fig.suptitle("F6: the VAE generators of Fig. 7, on our multimodal run (seed 0)")
    fig.tight_layout()
    save_figure(fig, path)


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
        Cell(label, label, quick_settings={**NO_RECHECK, **QUICK_HIGHWAY})
        for label in HIGHWAY_CELLS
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
        HIGHWAY_CELLS,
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
        "one per mode; a VAE trained on the demonstrations gives its samples fewer "
        "unique encodings than one trained on the archive, and samples from certain "
        "modes only.",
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
