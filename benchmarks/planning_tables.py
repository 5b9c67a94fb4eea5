"""Regenerates the planning rows of the paper's Tables 1-3 with lfbd.

Runs planning multimodal / upper / lower with both encodings (top-m, top-m +
likelihood) at the paper's budget for several seeds and prints, per experiment, total
and valid solutions and wall / CPU time (mean ± std over seeds) beside the paper's
figures, then one JSON line with every number.

    python benchmarks/planning_tables.py                 # 3 seeds, paper budget
    python benchmarks/planning_tables.py --seeds 0 --set evaluations=20000
    python benchmarks/planning_tables.py --quick   # seed 0, 3000 evaluations (CI)
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
from _common import arguments

import lfbd

#: (Table 2 total, valid), (Table 3 total, valid), Table 1 wall, Table 1 CPU.
PAPER = {
    "planning-multimodal": ("7703 ± 20", "6584 ± 38", "3m49s ± 1m6s", "13m1s ± 0m28s"),
    "planning-upper": ("2329 ± 47", "1999 ± 27", "2m33s ± 0m12s", "11m51s ± 1m18s"),
    "planning-lower": ("3920 ± 29", "3314 ± 34", "2m27s ± 0m44s", "12m3s ± 0m21s"),
    "planning-multimodal-likelihood": ("3810 ± 16", "3554 ± 6", "", ""),
    "planning-upper-likelihood": ("2685 ± 12", "2415 ± 15", "", ""),
    "planning-lower-likelihood": ("3761 ± 27", "3270 ± 7", "", ""),
}


def _mean_std(values: list[float], digits: int = 0) -> str:
    return f"{np.mean(values):.{digits}f} ± {np.std(values):.{digits}f}"


def _sides(run: lfbd.Run) -> dict[str, float]:
    """Share of valid elites passing above the obstacle: all, and the likeliest 10%."""
    data = run.archive.data(["solution", "valid", "log_likelihood"])
    valid = data["valid"]
    paths = run.environment.paths(data["solution"][valid])
    above = run.environment.passing_side(paths) > 0
    likelihood = data["log_likelihood"][valid]
    likely = likelihood >= np.quantile(likelihood, 0.9)
    return {
        "valid_above_share": float(above.mean()),
        "likely_above_share": float(above[likely].mean()),
    }


def main() -> None:
    parser = arguments(
        __doc__,
        quick="seed 0 at 3000 evaluations in a temporary folder (seconds)",
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--out", default="runs/planning-tables")
    parser.add_argument("--experiments", nargs="+", default=list(PAPER))
    args = parser.parse_args()
    if args.quick:
        args.seeds = [0]
        args.overrides += ["evaluations=3000", "initial_samples=1000"]
        args.out = tempfile.mkdtemp()

    results: dict[str, list[dict]] = {}
    for name in args.experiments:
        for seed in args.seeds:
            run = lfbd.run(
                name,
                overrides=args.overrides,
                seed=seed,
                out=Path(args.out) / f"{name}-seed{seed}",
                progress=False,
            )
            summary = {**run.summary, **_sides(run)}
            results.setdefault(name, []).append(summary)
            s = summary
            print(
                f"{name} seed {seed}: {s['total_solutions']} total, "
                f"{s['valid_solutions']} valid, {s['wall_time_s']:.1f} s wall, "
                f"{s['cpu_time_s']:.1f} s CPU; valid elites above the obstacle "
                f"{s['valid_above_share']:.0%}, among the most likely tenth "
                f"{s['likely_above_share']:.0%}",
                flush=True,
            )

    header = (
        "| experiment | total (lfbd) | valid (lfbd) | total (paper) | valid (paper) "
        "| wall s (lfbd) | CPU s (lfbd) | wall (paper) | CPU (paper) |"
    )
    print()
    print(header)
    print("|---" * 9 + "|")
    for name, summaries in results.items():
        total, valid, wall, cpu = PAPER.get(name, ("", "", "", ""))
        print(
            f"| {name} | {_mean_std([s['total_solutions'] for s in summaries])} "
            f"| {_mean_std([s['valid_solutions'] for s in summaries])} "
            f"| {total} | {valid} "
            f"| {_mean_std([s['wall_time_s'] for s in summaries], 1)} "
            f"| {_mean_std([s['cpu_time_s'] for s in summaries], 1)} | {wall} | {cpu} |"
        )
    print(
        json.dumps(
            {"seeds": args.seeds, "overrides": args.overrides, "results": results}
        )
    )


if __name__ == "__main__":
    main()
