"""Milliseconds per Franka rollout (100 waypoints), kinematic and dynamic.

The same ``--n`` random policies through each fidelity level, ``--repeats`` times
interleaved; prints the median and the spread, then one JSON line::

    python plugins/lfbd-franka/benchmarks/rollout_speed.py
    python plugins/lfbd-franka/benchmarks/rollout_speed.py --quick   # 5 x 1 (CI)
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from lfbd_franka import FrankaEnvironment


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--quick", action="store_true", help="5 policies, one repeat (seconds)"
    )
    args = parser.parse_args()
    if args.quick:
        args.n, args.repeats = 5, 1
    params = np.random.default_rng(0).uniform(0, 1, (args.n, 6))
    envs = {
        "kinematic": FrankaEnvironment(n_demos=2),
        "dynamic": FrankaEnvironment(n_demos=2, fidelity="dynamic"),
    }
    times: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.repeats):
        for name, env in envs.items():
            start = time.perf_counter()
            env.evaluate(params)
            times[name].append((time.perf_counter() - start) / args.n * 1e3)
    figures = {}
    for name, runs in times.items():
        runs.sort()
        figures[name] = {
            "ms_median": statistics.median(runs),
            "ms_min": runs[0],
            "ms_max": runs[-1],
        }
        print(
            f"{name:9} {statistics.median(runs):6.1f} ms per rollout "
            f"({runs[0]:.1f}-{runs[-1]:.1f}, {args.repeats} x {args.n} rollouts)"
        )
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
