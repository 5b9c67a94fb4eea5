"""Rollouts per second on Ray actors against the in-process evaluator.

1. A simulator with a realistic per-rollout cost (``--cost-ms``, default 7 ms, about
   one highway-env episode): rollouts per second with the local evaluator and with 1
   and 2 Ray workers. Target on a 2-core machine: 2 workers >= 1.7x one worker.
2. The cheap planning environment (microseconds per rollout): the overhead per
   rollout of the Ray path against ``local``.

Prints a table, then one JSON line::

    python benchmarks/ray_throughput.py
    python benchmarks/ray_throughput.py --quick   # 100 costly, 2000 cheap, once (CI)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import ray
from _common import arguments, per_second, print_json, repeated

from lfbd.envs import EnvironmentSpec
from lfbd.evaluators import (
    LocalEvaluator,
    RayEvaluator,
    init_local_ray,
    rollout_seeds,
)

HERE = Path(__file__).resolve().parent


def _rate(evaluator, params: np.ndarray, repeats: int) -> float:
    seeds = rollout_seeds(0, 0, len(params))
    evaluator.evaluate(params[:64], seeds[:64])  # warm-up: imports, numba, caches
    times = repeated(lambda: evaluator.evaluate(params, seeds), repeats)
    return per_second(len(params), times)


def main() -> None:
    parser = arguments(__doc__, quick="few rollouts, one repeat (seconds)", repeats=3)
    parser.add_argument("--cost-ms", type=float, default=7.0)
    parser.add_argument("--rollouts", type=int, default=1000)
    parser.add_argument("--cheap-rollouts", type=int, default=20_000)
    args = parser.parse_args()
    if args.quick:
        args.rollouts, args.cheap_rollouts, args.repeats = 100, 2000, 1

    sys.path.insert(0, str(HERE))
    init_local_ray(2, pythonpath=[HERE])
    rng = np.random.default_rng(0)
    try:
        costly = EnvironmentSpec(
            "_costly_environment:CostlyPlanningEnvironment", {"cost_ms": args.cost_ms}
        )
        params = rng.uniform(-5, 5, size=(args.rollouts, 6))
        costly_local = _rate(LocalEvaluator(costly), params, args.repeats)
        rates = {}
        for workers in (1, 2):
            with RayEvaluator(costly, workers=workers) as evaluator:
                rates[workers] = _rate(evaluator, params, args.repeats)

        cheap = EnvironmentSpec("planning")
        cheap_params = rng.uniform(-5, 5, size=(args.cheap_rollouts, 6))
        cheap_local = _rate(LocalEvaluator(cheap), cheap_params, args.repeats)
        with RayEvaluator(cheap, workers=2) as evaluator:
            cheap_ray = _rate(evaluator, cheap_params, args.repeats)
    finally:
        ray.shutdown()

    figures = {
        "cost_ms": args.cost_ms,
        "costly_local_per_s": costly_local,
        "costly_ray1_per_s": rates[1],
        "costly_ray2_per_s": rates[2],
        "ray2_over_ray1": rates[2] / rates[1],
        "cheap_local_per_s": cheap_local,
        "cheap_ray2_per_s": cheap_ray,
        "ray_overhead_us_per_rollout": 1e6 * (1 / cheap_ray - 1 / cheap_local),
    }
    rows = [
        (f"{args.cost_ms:g} ms rollouts, local", f"{costly_local:,.0f}/s", ""),
        (f"{args.cost_ms:g} ms rollouts, ray 1 worker", f"{rates[1]:,.0f}/s", ""),
        (f"{args.cost_ms:g} ms rollouts, ray 2 workers", f"{rates[2]:,.0f}/s", ""),
        ("ray 2 workers / 1 worker", f"{figures['ray2_over_ray1']:.2f}x", ">= 1.7x"),
        ("planning rollouts, local", f"{cheap_local:,.0f}/s", ""),
        ("planning rollouts, ray 2 workers", f"{cheap_ray:,.0f}/s", ""),
        (
            "ray overhead per rollout",
            f"{figures['ray_overhead_us_per_rollout']:.1f} us",
            "",
        ),
    ]
    print(f"| {'figure':<36} | {'measured':>14} | {'target':>8} |")
    print(f"|{'-' * 38}|{'-' * 16}|{'-' * 10}|")
    for name, value, target in rows:
        print(f"| {name:<36} | {value:>14} | {target:>8} |")
    print_json(figures)


if __name__ == "__main__":
    main()
