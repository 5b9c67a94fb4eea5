"""Post-hoc search on the paper-budget planning archives (Sec. 5, Fig. 10).

Trains (or loads, with ``--runs DIR`` holding earlier run folders) the
planning-multimodal, -upper and -lower archives and reports:

- how many elites of the multimodal archive stay valid with a second obstacle
  (the paper: 1738);
- for held-out demonstrations (new Bézier paths, not in the training set), the
  trajectory distance from the demo to each of its 5 closest elites by code, against
  the distance to the median valid elite;
- valid elites per mode (above / below the obstacle), overall and among the most
  likely tenth, for each archive.

Prints tables, then one JSON line::

    python benchmarks/planning_search.py
    python benchmarks/planning_search.py --quick   # 3000-evaluation runs, temp folder
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from _common import arguments, print_json

import lfbd
from lfbd.envs import PlanningEnvironment
from lfbd.trajectories import resample
from lfbd.views import demo_distances, search

EXPERIMENTS = ("planning-multimodal", "planning-upper", "planning-lower")


QUICK = ["evaluations=3000", "initial_samples=1000"]


def _load_or_run(
    name: str, runs: Path, seed: int, overrides: list[str] | None = None
) -> lfbd.Run:
    folder = runs / f"{name}-seed{seed}"
    if (folder / "archive.npz").is_file():
        return lfbd.load_run(folder)
    lfbd.run(name, seed=seed, out=folder, overrides=overrides, progress=False)
    return lfbd.load_run(folder)


def _held_out_matches(multimodal, seed: int, per_side: int) -> list[dict]:
    """The 5 elites closest to each held-out demonstration, against the median
    distance of every valid elite to it; printed as a table."""
    held_out = PlanningEnvironment(demo_seed=seed, n_demos_per_side=per_side).demos()
    data = multimodal.archive.data()
    valid_states = multimodal.environment.evaluate(
        data["solution"][data["valid"]]
    ).states
    valid_resampled = resample(valid_states)
    matches = []
    print("\n| held-out demo | side | 5 closest: trajectory distance | median valid |")
    print("|---|---|---|---|")
    sides = multimodal.environment.modes(held_out)
    for k, demo in enumerate(held_out):
        found = search.closest_to_demo(multimodal, demo, n=5)
        found_resampled = resample(search.trajectories(multimodal, found))
        demo_resampled = resample([demo])[0]
        closest = demo_distances(demo_resampled, found_resampled)
        median = float(np.median(demo_distances(demo_resampled, valid_resampled)))
        matches.append(
            {
                "demo": k,
                "side": str(sides[k]),
                "code_distance": found["distance"].round(4).tolist(),
                "trajectory_distance": closest.round(3).tolist(),
                "median_valid_distance": round(median, 3),
            }
        )
        print(
            f"| {k} | {sides[k]} | {', '.join(f'{d:.2f}' for d in closest)} "
            f"| {median:.2f} |"
        )
    return matches


def _modes_table(runs: dict) -> dict:
    """Valid elites per mode (all and the top 10 % by likelihood) and beyond the
    demonstrations, per archive; printed as a table."""
    print(
        "\n| archive | valid | above | below | top-10% above | top-10% below "
        "| beyond demos |"
    )
    print("|---|---|---|---|---|---|---|")
    modes = {}
    for name, run in runs.items():
        analysis = run.summary["analysis"]
        m = analysis["modes"]
        top = m["valid_elites_top_10pct_likelihood"]
        every = m["valid_elites"]
        modes[name] = {**m, "beyond_demonstrations": analysis["beyond_demonstrations"]}
        print(
            f"| {name} | {analysis['valid_elites']} "
            f"| {every.get('above', 0)} | {every.get('below', 0)} "
            f"| {top.get('above', 0)} | {top.get('below', 0)} "
            f"| {analysis['beyond_demonstrations']} |"
        )
    return modes


def main() -> None:
    parser = arguments(
        __doc__,
        quick="3000-evaluation runs in a temporary folder (seconds; the same steps)",
    )
    parser.add_argument("--runs", default="runs/planning-search")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--held-out-seed", type=int, default=123)
    parser.add_argument("--held-out", type=int, default=3, help="demos per side")
    args = parser.parse_args()
    overrides = QUICK if args.quick else None
    folder = Path(tempfile.mkdtemp()) if args.quick else Path(args.runs)
    runs = {
        name: _load_or_run(name, folder, args.seed, overrides) for name in EXPERIMENTS
    }
    multimodal = runs["planning-multimodal"]

    constraint = search.by_constraint(multimodal, "planning-second-obstacle")
    print(
        f"second obstacle: {len(constraint)} of {len(multimodal.archive)} elites "
        f"valid (paper: 1738)"
    )

    matches = _held_out_matches(multimodal, args.held_out_seed, args.held_out)
    modes = _modes_table(runs)
    print_json(
        {
            "second_obstacle_valid": len(constraint),
            "archive_size": len(multimodal.archive),
            "held_out": matches,
            "modes": modes,
        }
    )


if __name__ == "__main__":
    main()
