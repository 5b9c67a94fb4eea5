"""Milliseconds per 151-state highway episode (target: <= 10 ms on a 2-core machine).

Drives valid scripted demonstrations (full-length episodes) and random policies
(which often end early), and prints a table plus one JSON line::

    python plugins/lfbd-highway/benchmarks/episode_speed.py
    python plugins/lfbd-highway/benchmarks/episode_speed.py --quick   # fewer (CI)
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from lfbd_highway import PARAM_DIM, HighwayOvertakingEnvironment, TanhPolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="5 and 30 episodes, not 50 and 300"
    )
    args = parser.parse_args()
    scale = 10 if args.quick else 1
    env = HighwayOvertakingEnvironment()
    rng = np.random.default_rng(0)
    # A scripted demonstration driver drives full episodes.
    driver = env._controller(*env._driver(rng, side=1))
    full = []
    for _ in range(50 // scale):
        start = time.perf_counter()
        states, _, _ = env.episode(driver)
        full.append((time.perf_counter() - start) / 1e-3)
    assert len(states) == 151
    policies = rng.uniform(-1, 1, size=(300 // scale, PARAM_DIM))
    start = time.perf_counter()
    rollouts = env.evaluate(policies)
    random_ms = (time.perf_counter() - start) / len(policies) * 1e3
    policy = TanhPolicy(policies[0])
    features = env.features(np.array([0.0, 4.0, 1.0, 0.0]))
    start = time.perf_counter()
    for _ in range(10_000 // scale):
        policy(features)
    forward_us = (time.perf_counter() - start) / (10_000 // scale) * 1e6
    figures = {
        "full_episode_ms": statistics.median(full),
        "random_policy_episode_ms": random_ms,
        "random_policy_mean_states": float(rollouts.states.lengths.mean()),
        "policy_forward_us": forward_us,
    }
    print(
        f"full 151-state episode (scripted driver): {figures['full_episode_ms']:.2f} ms"
    )
    print(
        f"random policy episode: {random_ms:.2f} ms "
        f"({figures['random_policy_mean_states']:.0f} states on average)"
    )
    print(f"policy forward pass: {forward_us:.1f} us")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
