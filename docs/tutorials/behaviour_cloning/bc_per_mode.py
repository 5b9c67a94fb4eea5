"""Behaviour cloning per mode from an lfbd archive exported to Minari.

Usage: python bc_per_mode.py DATASETS_FOLDER DATASET_ID [--steps N]

For each mode the episodes' metadata name (above / below the obstacle), a small
torch MLP learns the action (the next displacement) from the observation and the
time step. Each policy is then rolled out from the start, with small noise on its
first state, and the planning environment says which side the path passes and
whether it is valid.
"""

from __future__ import annotations

import argparse
import json
import os

import minari
import numpy as np
import torch

from lfbd.envs import make
from lfbd.trajectories import TrajectoryBatch

torch.set_num_threads(1)


def episodes_by_mode(dataset, likeliest: float) -> dict[str, list]:
    """The dataset's episodes by the mode in their metadata: in each mode, the
    ``likeliest`` fraction by the elites' log-likelihood."""
    metadata = dataset.storage.get_episode_metadata(dataset.episode_indices)
    groups: dict[str, list] = {}
    for episode, meta in zip(dataset.iterate_episodes(), metadata, strict=True):
        groups.setdefault(str(meta["mode"]), []).append(
            (meta["log_likelihood"], episode)
        )
    kept = {}
    for mode, scored in sorted(groups.items()):
        scored.sort(key=lambda pair: -pair[0])
        kept[mode] = [
            episode for _, episode in scored[: max(1, round(likeliest * len(scored)))]
        ]
    return kept


def features(observations: np.ndarray, steps: int) -> np.ndarray:
    """``(T, 3)`` policy inputs: the position and the time step scaled to [0, 1]."""
    time = np.arange(len(observations))[:, None] / steps
    return np.hstack([observations, time])


def train(episodes: list, steps: int, seed: int) -> torch.nn.Module:
    """An MLP ``(x, y, t) -> (dx, dy)`` fitted by mean squared error."""
    inputs = np.vstack([features(e.observations[:-1], steps) for e in episodes])
    targets = np.vstack([e.actions for e in episodes])
    x = torch.tensor(inputs, dtype=torch.float32)
    y = torch.tensor(targets, dtype=torch.float32)
    torch.manual_seed(seed)
    policy = torch.nn.Sequential(
        torch.nn.Linear(3, 64),
        torch.nn.Tanh(),
        torch.nn.Linear(64, 64),
        torch.nn.Tanh(),
        torch.nn.Linear(64, 2),
    )
    optimiser = torch.optim.Adam(policy.parameters(), lr=3e-3)
    # Down to zero by the end: the last steps settle instead of jittering.
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, args.steps)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(args.steps):
        batch = torch.randint(len(x), (1024,), generator=generator)
        loss = torch.nn.functional.mse_loss(policy(x[batch]), y[batch])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
    return policy


def roll_out(policy, start: np.ndarray, steps: int) -> np.ndarray:
    """``(steps + 1, 2)`` states from ``start``, each the last plus the action."""
    states = [np.asarray(start, dtype=np.float64)]
    with torch.no_grad():
        for t in range(steps):
            inputs = torch.tensor([[*states[-1], t / steps]], dtype=torch.float32)
            states.append(states[-1] + policy(inputs).numpy()[0])
    return np.array(states)


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("datasets")
parser.add_argument("dataset_id")
parser.add_argument("--steps", type=int, default=3000, help="gradient steps per mode")
parser.add_argument("--rollouts", type=int, default=20)
parser.add_argument("--seed", type=int, default=0, help="of the training")
parser.add_argument("--out", default="bc-per-mode.json")
parser.add_argument(
    "--likeliest",
    type=float,
    default=1.0,
    help="clone only this fraction of each mode's episodes, the likeliest",
)
parser.add_argument(
    "--pooled", action="store_true", help="also fit one policy to every episode"
)
args = parser.parse_args()

os.environ["MINARI_DATASETS_PATH"] = os.path.abspath(args.datasets)
dataset = minari.load_dataset(args.dataset_id)
env = make("planning")
rng = np.random.default_rng(0)
results = {}
groups = episodes_by_mode(dataset, args.likeliest)
if args.pooled:
    groups["pooled"] = [episode for group in list(groups.values()) for episode in group]
for mode, episodes in groups.items():
    steps = len(episodes[0].actions)
    policy = train(episodes, steps, seed=args.seed)
    starts = episodes[0].observations[0] + rng.normal(0, 0.05, (args.rollouts, 2))
    paths = np.stack([roll_out(policy, start, steps) for start in starts])
    reward, valid, _ = env.score(paths)
    sides = env.modes(TrajectoryBatch.from_array(paths))
    names, counts = np.unique(sides, return_counts=True)
    results[mode] = {
        "episodes": len(episodes),
        "rollouts": args.rollouts,
        "in_mode": int(np.sum(sides == mode)),
        "sides": {str(k): int(v) for k, v in zip(names, counts, strict=True)},
        "valid": int(valid.sum()),
        "bc_reward_mean": float(reward.mean()),
        "data_reward_mean": float(np.mean([e.rewards.sum() for e in episodes])),
    }

print(
    f"{'mode':8} {'episodes':>8} {'valid':>6} {'BC reward':>10} {'data reward':>12}"
    "  rollouts by side"
)
for mode, r in results.items():
    sides = ", ".join(f"{side} {count}" for side, count in r["sides"].items())
    print(
        f"{mode:8} {r['episodes']:8d} {r['valid']:3d}/{r['rollouts']:<2d} "
        f"{r['bc_reward_mean']:10.2f} {r['data_reward_mean']:12.2f}  {sides}"
    )
with open(args.out, "w") as handle:
    json.dump(results, handle, indent=1)
