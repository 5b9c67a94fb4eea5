"""The batch twin against highway-env: equivalence and speed, in one run.

Drives the same policies in both simulators and prints

- **equivalence**: the largest position error (m) and heading error (rad) over every
  state, and how many episodes differ in length, validity, crash flag or reward
  (beyond 1e-12), for 10^4 random policies (uniform in [-1, 1], as the initial
  samples), the 40 demonstration controllers and the valid elites of a small twin
  run (network policies that drive whole episodes);
- **speed**: episodes per second of each simulator on the same policies (the twin on
  one thread and on all; highway-env on one core), and the per-episode ratio;
- with ``--paper-run``, a full ``highway-multimodal`` run at the paper's budget on
  the twin, its final re-check of every elite in highway-env included, phase by
  phase.

::

    python plugins/lfbd-highway/benchmarks/twin.py [--random 10000] [--paper-run]
    python plugins/lfbd-highway/benchmarks/twin.py --quick   # seconds (CI)

The last line is the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import lfbd
from lfbd.envs import Rollouts
from lfbd_highway import PARAM_DIM, HighwayOvertakingEnvironment


def compare(expected: Rollouts, actual: Rollouts) -> dict[str, float | int]:
    """Largest state errors and the number of episodes that disagree."""
    same_length = expected.states.lengths == actual.states.lengths
    figures: dict[str, float | int] = {
        "episodes": len(expected),
        "states": int(expected.states.lengths.sum()),
        "length_differs": int((~same_length).sum()),
        "valid_differs": int((expected.valid != actual.valid).sum()),
        "crashed_differs": int(
            (expected.info["crashed"] != actual.info["crashed"]).sum()
        ),
        "reward_differs": int((np.abs(expected.reward - actual.reward) > 1e-12).sum()),
        "valid": int(expected.valid.sum()),
    }
    if same_length.all():
        figures.update(state_errors(expected.states.states, actual.states.states))
    return figures


def state_errors(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """Largest position (m) and heading (rad) differences of two ``(N, 4)`` arrays
    of ``(x, y, cos h, sin h)`` states."""
    heading = np.arctan2(a[:, 3], a[:, 2]) - np.arctan2(b[:, 3], b[:, 2])
    return {
        "max_position_error_m": float(np.abs(a[:, :2] - b[:, :2]).max()),
        "max_heading_error_rad": float(np.abs(np.angle(np.exp(1j * heading))).max()),
    }


def timed(function, repeats: int) -> tuple[float, float, float]:
    """Median, smallest and largest seconds of ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times), max(times)


def speed(name: str, twin, highway_env, params: np.ndarray, repeats: int) -> dict:
    """Episodes per second of both simulators on ``params`` (highway-env on at most
    2000 of them: it is the slow one)."""
    n = len(params)
    m = min(n, 2000)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    one = timed(lambda: twin.evaluate(params), repeats)
    numba.set_num_threads(threads)
    every = timed(lambda: twin.evaluate(params), repeats)
    highway = timed(lambda: highway_env.evaluate(params[:m]), 1)
    per_episode = {
        "twin_1_thread": one[0] / n,
        f"twin_{threads}_threads": every[0] / n,
        "highway_env": highway[0] / m,
    }
    figures = {
        "episodes": n,
        "episodes_per_s": {k: 1 / v for k, v in per_episode.items()},
        "twin_1_thread_spread_eps": [n / one[2], n / one[1]],
        "ratio_1_thread": per_episode["highway_env"] / per_episode["twin_1_thread"],
        f"ratio_{threads}_threads": per_episode["highway_env"]
        / per_episode[f"twin_{threads}_threads"],
    }
    rates = figures["episodes_per_s"]
    print(
        f"  {name:<28} twin {rates['twin_1_thread']:>9.0f} ep/s on 1 thread "
        f"({n / one[2]:.0f}-{n / one[1]:.0f}), "
        f"{rates[f'twin_{threads}_threads']:>9.0f} on {threads}; "
        f"highway-env {rates['highway_env']:>5.0f} ep/s; "
        f"ratio {figures['ratio_1_thread']:.0f}x (1 thread), "
        f"{figures[f'ratio_{threads}_threads']:.0f}x ({threads})"
    )
    return figures


def paper_run(workers: int | None) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        result = lfbd.run(
            "highway-multimodal",
            out=Path(folder) / "run",
            progress=False,
            overrides=(
                []
                if workers is None
                else ["evaluator.name=ray", f"evaluator.workers={workers}"]
            ),
        )
        wall = time.perf_counter() - start
    summary = result.summary
    figures = {
        "wall_s": wall,
        "timing": summary["timing"],
        "total_solutions": summary["total_solutions"],
        "valid_solutions": summary["valid_solutions"],
        "constraints": summary["constraints"],
    }
    phases = ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in summary["timing"].items())
    print(f"paper-budget run on the twin: {wall:.1f} s ({phases})")
    print(f"  {summary['total_solutions']} elites, {summary['valid_solutions']} valid")
    print(f"  re-checked in highway-env: {summary['constraints']['highway']}")
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=10_000, help="random policies")
    parser.add_argument("--repeats", type=int, default=5, help="twin timing repeats")
    parser.add_argument(
        "--paper-run", action="store_true", help="also time a paper-budget run"
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="Ray workers for --paper-run"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="300 random policies, a 2000-evaluation run, one timing repeat",
    )
    args = parser.parse_args()
    whole_episodes, small_run = 10_000, ["evaluations=6000", "initial_samples=2000"]
    if args.quick:
        args.random, args.repeats, whole_episodes = 300, 1, 300
        small_run = ["evaluations=2000", "initial_samples=1000"]
    highway_env = HighwayOvertakingEnvironment(simulator="highway-env")
    twin = HighwayOvertakingEnvironment(simulator="twin")
    twin.evaluate(np.zeros((2, PARAM_DIM)))  # compile (or load numba's cache)

    random = np.random.default_rng(0).uniform(-1, 1, (args.random, PARAM_DIM))
    with tempfile.TemporaryDirectory() as folder:
        small = lfbd.run(
            "highway-multimodal",
            overrides=[*small_run, "constraints=[]"],
            out=Path(folder) / "run",
            progress=False,
        )
    elites = small.archive.data("solution")[small.archive.data("valid")]

    figures: dict[str, dict] = {"equivalence": {}, "speed": {}}
    print("equivalence (highway-env against the twin):")
    demos = compare_demos(highway_env, twin)
    figures["equivalence"]["demonstrations"] = demos
    print(f"  {'40 demonstration drivers':<28} {demos}")
    for name, params in (
        (f"{args.random} random policies", random),
        (f"{len(elites)} valid elites", elites),
    ):
        found = compare(highway_env.evaluate(params), twin.evaluate(params))
        figures["equivalence"][name] = found
        print(f"  {name:<28} {found}")

    print("speed (episodes per second):")
    figures["speed"]["random"] = speed(
        f"{args.random} random policies", twin, highway_env, random, args.repeats
    )
    whole = np.tile(elites, (max(1, whole_episodes // len(elites)), 1))
    figures["speed"]["whole_episodes"] = speed(
        f"{len(whole)} whole episodes", twin, highway_env, whole, args.repeats
    )
    if args.paper_run:
        figures["paper_run"] = paper_run(args.workers)
    print(json.dumps(figures))


def compare_demos(highway_env, twin) -> dict[str, float | int]:
    a, b = highway_env.demos(), twin.demos()
    same = np.array_equal(a.offsets, b.offsets)
    out: dict[str, float | int] = {"episodes": len(a), "length_differs": int(not same)}
    if same:
        out.update(state_errors(a.states, b.states))
    return out


if __name__ == "__main__":
    main()
