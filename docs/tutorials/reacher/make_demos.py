"""Scripted state-only demonstrations for Reacher-v5 (MuJoCo), in two modes.

The two-link arm reaches the target of ``reset(seed=0)`` either with the elbow bent
one way (``elbow-up``: the elbow angle positive) or the other (``elbow-down``). A
demonstration solves the arm's inverse kinematics for the target with the chosen
elbow sign and drives the joints there with a PD controller, from a start jittered
by a small seeded torque in the first steps (so that the demonstrations of a mode
differ a little). The states saved are the observation's first four coordinates,
``(cos q1, cos q2, sin q1, sin q2)``, one ``(51, 4)`` array each, in ``demos.npz``.

    python make_demos.py demos.npz
"""

from __future__ import annotations

import sys

import gymnasium
import numpy as np

#: Reacher-v5's link lengths: shoulder to elbow, elbow to fingertip (reacher.xml).
LINKS = (0.1, 0.11)
#: The reset seed of every demonstration and of the experiment (one target).
RESET_SEED = 0


def joint_targets(x: float, y: float, elbow: float) -> np.ndarray:
    """The two joint angles that put the fingertip at ``(x, y)``, the elbow angle
    of sign ``elbow``."""
    l1, l2 = LINKS
    cosine = np.clip((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1, 1)
    q2 = elbow * np.arccos(cosine)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.array([q1, q2])


def demonstrate(elbow: float, jitter: int, steps: int = 50) -> np.ndarray:
    """``(steps + 1, 4)`` states of one scripted reach."""
    env = gymnasium.make("Reacher-v5", max_episode_steps=steps)
    observation, _ = env.reset(seed=RESET_SEED)
    target = joint_targets(observation[4], observation[5], elbow)
    push = np.random.default_rng(jitter).uniform(-0.5, 0.5, 2)
    states = [observation[:4]]
    for t in range(steps):
        angles = np.arctan2(observation[2:4], observation[0:2])
        error = (target - angles + np.pi) % (2 * np.pi) - np.pi
        action = 2.0 * error - 0.3 * observation[6:8] + (push if t < 3 else 0.0)
        observation, *_ = env.step(np.clip(action, -1, 1))
        states.append(observation[:4])
    env.close()
    if np.linalg.norm(observation[8:10]) > 0.01:
        raise RuntimeError(f"the scripted reach (elbow {elbow}) missed the target")
    return np.array(states, dtype=np.float64)


def main(path: str) -> None:
    demos = {
        f"{mode}_{jitter}": demonstrate(elbow, jitter)
        for mode, elbow in (("elbow-up", 1.0), ("elbow-down", -1.0))
        for jitter in range(5)
    }
    np.savez(path, **demos)
    print(f"wrote {len(demos)} demonstrations to {path}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "demos.npz")
