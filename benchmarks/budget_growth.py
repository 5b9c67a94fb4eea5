"""How a planning run's cost grows with its budget: 10^5, 10^6 and 10^7 evaluations.

Each budget runs ``planning-multimodal`` (hashed archive, plots off) in a fresh child
process and reports its wall time (the run, the search alone), its elites and its peak
resident memory. Time should grow no faster than linearly with the budget: the
search's seconds per 10^5 evaluations at the largest budget against the smallest's
(``search_growth``, 1.0 = exactly linear). Targets: 10^7 evaluations in <= 90 s and
<= 4 GiB. Prints a table and one JSON line::

    python benchmarks/budget_growth.py
    python benchmarks/budget_growth.py --quick   # 5000, 10^4, 2 x 10^4 (CI)
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from _common import arguments, planning_run_in_child, print_json, print_table

BUDGETS = (100_000, 1_000_000, 10_000_000)
QUICK_BUDGETS = (5_000, 10_000, 20_000)
TARGETS = {"run_wall_s": 90.0, "peak_rss_mib": 4096.0}


def _run(evaluations: int, folder: Path) -> dict[str, float]:
    """One run of ``evaluations`` in a child process: its figures."""
    initial = 10_000 if evaluations >= 100_000 else 1000
    overrides = [f"evaluations={evaluations}", f"initial_samples={initial}"]
    return planning_run_in_child(folder, [*overrides, "plots=false", "analysis=false"])


def main() -> None:
    parser = arguments(__doc__, quick="5000, 10^4 and 2 x 10^4 evaluations (seconds)")
    args = parser.parse_args()
    budgets = QUICK_BUDGETS if args.quick else BUDGETS
    figures: dict[int, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for evaluations in budgets:
            figures[evaluations] = _run(evaluations, Path(tmp) / str(evaluations))
    per_1e5 = {n: f["search_s"] / (n / 1e5) for n, f in figures.items()}
    growth = per_1e5[budgets[-1]] / per_1e5[budgets[0]]
    print_table(
        ["evaluations", "wall s", "search s", "search s / 10^5", "elites", "peak MiB"],
        [
            (
                f"{n:,}",
                f"{f['run_wall_s']:.1f}",
                f"{f['search_s']:.1f}",
                f"{per_1e5[n]:.2f}",
                f"{f['elites']:,}",
                f"{f['peak_rss_mib']:.0f}",
            )
            for n, f in figures.items()
        ],
    )
    largest = figures[budgets[-1]]
    print(
        f"largest budget: {largest['run_wall_s']:.1f} s (target <= "
        f"{TARGETS['run_wall_s']:.0f} s at 10^7), {largest['peak_rss_mib']:.0f} MiB "
        "(target <= 4096); search "
        f"cost per evaluation x{growth:.2f} from the smallest budget to the largest "
        "(<= 1: no faster than linear)"
    )
    print_json(
        {
            "quick": args.quick,
            "runs": {str(n): f for n, f in figures.items()},
            "search_growth": growth,
        }
    )


if __name__ == "__main__":
    main()
