"""Speed of the ``vae`` encoder on this machine.

- training: the paper's 30 000 Adam steps on the 28 multimodal planning
  demonstrations (``--iterations`` to change), seconds;
- encoding: 50-state planning trajectories per second (posterior means and per-state
  ELBO in one pass, no gradients), median and spread of ``--repeats`` passes over
  ``--n`` trajectories.

Prints a table, then one JSON line::

    python plugins/lfbd-vae/benchmarks/vae_speed.py
    python plugins/lfbd-vae/benchmarks/vae_speed.py --iterations 3000   # a quick look
    python plugins/lfbd-vae/benchmarks/vae_speed.py --threads share   # all the cores
    python plugins/lfbd-vae/benchmarks/vae_speed.py --quick   # seconds (CI)
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from lfbd.envs import make
from lfbd_vae import VAEEncoder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=30_000)
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--threads",
        default="1",
        help="the encoder's torch threads: a number, or 'share' for the whole share "
        "of the cores (default: 1, the encoder's default)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="300 iterations, 2000 trajectories, one pass (seconds)",
    )
    args = parser.parse_args()
    if args.quick:
        args.iterations, args.n, args.repeats = 300, 2000, 1

    env = make("planning")
    demos = env.demos()
    start = time.perf_counter()
    threads = None if args.threads == "share" else int(args.threads)
    encoder = VAEEncoder(iterations=args.iterations, threads=threads).fit(demos)
    train_s = time.perf_counter() - start

    params = np.random.default_rng(0).uniform(-5, 5, (args.n, env.param_dim))
    trajectories = env.evaluate(params).states
    encoder.encode_and_score(env.evaluate(params[:10]).states)  # warm up
    rates = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        encoder.encode_and_score(trajectories)
        rates.append(args.n / (time.perf_counter() - start))
    rates.sort()
    median = statistics.median(rates)
    print(
        f"training, {args.iterations} iterations, threads {args.threads}: "
        f"{train_s:.1f} s"
    )
    print(
        f"encoding {args.n} trajectories of 50 states: {median:,.0f} per s "
        f"(min {rates[0]:,.0f}, max {rates[-1]:,.0f}, {args.repeats} passes)"
    )
    print(
        json.dumps(
            {
                "iterations": args.iterations,
                "threads": args.threads,
                "train_s": train_s,
                "encode_per_s_median": median,
                "encode_per_s_min": rates[0],
                "encode_per_s_max": rates[-1],
            }
        )
    )


if __name__ == "__main__":
    main()
