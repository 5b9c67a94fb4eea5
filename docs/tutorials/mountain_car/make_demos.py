"""Scripted state-only demonstrations for MountainCarContinuous-v0, in two modes.

The car cannot drive straight up the right hill; it must swing. A demonstration
first pushes one way until the car stops climbing, then always pushes in the
direction it moves (pumping energy) until it reaches the flag:

- ``left-first``: the first push is to the left (up the left slope, then back);
- ``right-first``: the first push is to the right (a short climb, rolling back,
  then the left slope, then the goal).

Each mode is demonstrated from three seeded start positions. The states saved are
the raw observations ``(position, velocity)``, one ``(T_i, 2)`` array per
demonstration, in ``demos.npz``.

    python make_demos.py demos.npz
"""

from __future__ import annotations

import sys

import gymnasium
import numpy as np


def demonstrate(first_push: float, seed: int, max_steps: int = 300) -> np.ndarray:
    """``(T, 2)`` observations of one scripted episode."""
    env = gymnasium.make("MountainCarContinuous-v0", max_episode_steps=max_steps)
    observation, _ = env.reset(seed=seed)
    states = [observation]
    pumping = False
    for _ in range(max_steps):
        velocity = observation[1]
        # Push first_push until the car turns back, then follow the velocity.
        pumping = pumping or velocity * first_push < 0
        action = np.sign(velocity) if pumping else first_push
        observation, _, terminated, truncated, _ = env.step(np.array([action]))
        states.append(observation)
        if terminated or truncated:
            break
    env.close()
    if not terminated:
        raise RuntimeError(f"the scripted swing (push {first_push}) did not finish")
    return np.array(states, dtype=np.float64)


def main(path: str) -> None:
    demos = {
        f"{mode}_{seed}": demonstrate(push, seed)
        for mode, push in (("left-first", -1.0), ("right-first", 1.0))
        for seed in range(3)
    }
    np.savez(path, **demos)
    for name, states in demos.items():
        print(f"{name}: {len(states)} states")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "demos.npz")
