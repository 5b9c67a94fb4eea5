"""Rollouts per second of the ``gymnasium`` environment against a one-at-a-time loop.

For each gymnasium id, the same ``--batch`` random policies (same parameters, same
per-rollout seeds) run

- **batched**: ``GymnasiumEnvironment.evaluate``: one sub-environment per policy,
  every step's actions from one batched forward pass, finished sub-environments
  masked out;
- **one at a time**: one gymnasium environment, one policy after another, the
  policy's forward pass on one observation per step (what a hand-written wrapper
  does).

Both must give the same rewards (checked). Each variant is timed ``--repeats``
times, interleaved; the table gives the median and the spread (min–max) of the
rollouts per second, and steps per second. Last, one JSON line with every figure::

    python benchmarks/gymnasium_rollouts.py
    python benchmarks/gymnasium_rollouts.py --batch 100 --repeats 3   # a quick look
    python benchmarks/gymnasium_rollouts.py --quick   # 20 policies, once (CI)
"""

from __future__ import annotations

import statistics
import time

import gymnasium
import numpy as np
from _common import arguments, print_json

from lfbd.envs import make
from lfbd.utils import rollout_seeds

CASES = [
    ("MountainCarContinuous-v0", {"policy": {"name": "mlp", "hidden": [8]}}, 300),
    ("CartPole-v1", {"policy": {"name": "linear"}}, 500),
    ("Pendulum-v1", {"policy": {"name": "mlp", "hidden": [16]}}, 200),
]


def one_at_a_time(env, params, seeds) -> tuple[np.ndarray, int]:
    """Rewards and total steps of the policies run one by one in one environment."""
    single = gymnasium.make(env.id, max_episode_steps=env.max_steps)
    rewards, steps = np.zeros(len(params)), 0
    for i, (theta, seed) in enumerate(zip(params, seeds, strict=True)):
        layers = env.policy.unpack(theta[None])
        observation, _ = single.reset(seed=int(seed))
        for _ in range(env.max_steps):
            action = env.actions(layers, np.asarray(observation)[None])[0]
            observation, reward, terminated, truncated, _ = single.step(action)
            rewards[i] += reward
            steps += 1
            if terminated or truncated:
                break
    single.close()
    return rewards, steps


def main() -> None:
    parser = arguments(__doc__, quick="20 policies, one repeat (seconds)", repeats=5)
    parser.add_argument("--batch", type=int, default=500)
    args = parser.parse_args()
    if args.quick:
        args.batch, args.repeats = 20, 1

    figures = {}
    print(f"{args.batch} policies per batch, median (min-max) of {args.repeats}")
    print(f"{'id':26} {'variant':14} {'rollouts/s':>22} {'steps/s':>10}")
    for env_id, kwargs, max_steps in CASES:
        env = make("gymnasium", id=env_id, max_steps=max_steps, **kwargs)
        low, high = env.param_bounds.T
        params = np.random.default_rng(0).uniform(
            low, high, size=(args.batch, env.param_dim)
        )
        seeds = rollout_seeds(0, 0, args.batch)
        env.evaluate(params[:2], seeds[:2])  # build and warm the sub-environments
        times: dict[str, list[float]] = {"batched": [], "one_at_a_time": []}
        for _ in range(args.repeats):
            start = time.perf_counter()
            rollouts = env.evaluate(params, seeds)
            times["batched"].append(time.perf_counter() - start)
            start = time.perf_counter()
            rewards, steps = one_at_a_time(env, params, seeds)
            times["one_at_a_time"].append(time.perf_counter() - start)
        np.testing.assert_allclose(rollouts.reward, rewards)
        assert steps == int(rollouts.info["steps"].sum())
        figures[env_id] = {"steps": steps, "batch": args.batch}
        for variant, runs in times.items():
            rates = sorted(args.batch / t for t in runs)
            median = statistics.median(rates)
            figures[env_id][variant] = {
                "rollouts_per_s_median": median,
                "rollouts_per_s_min": rates[0],
                "rollouts_per_s_max": rates[-1],
                "steps_per_s_median": median * steps / args.batch,
            }
            spread = f"{median:8.0f} ({rates[0]:.0f}-{rates[-1]:.0f})"
            print(
                f"{env_id:26} {variant:14} {spread:>22} "
                f"{median * steps / args.batch:10.0f}"
            )
        speedup = (
            figures[env_id]["batched"]["rollouts_per_s_median"]
            / figures[env_id]["one_at_a_time"]["rollouts_per_s_median"]
        )
        figures[env_id]["speedup"] = speedup
        print(f"{'':26} {'speed-up':14} {speedup:>21.2f}x")
        env.close()
    print_json(figures)


if __name__ == "__main__":
    main()
