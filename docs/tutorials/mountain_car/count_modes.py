"""Valid elites of a MountainCar run per mode: which way the car first swings.

The mode of a trajectory of ``(position, velocity)`` states is the sign of the first
velocity whose magnitude passes ``0.005`` (a tenth of the velocity a swing reaches):
``left-first`` or ``right-first``. The elites are re-simulated with the seeds their
rollouts ran with, so these are the trajectories the archive encoded.

    python count_modes.py runs/mountain-car
"""

from __future__ import annotations

import sys
from collections import Counter

import numpy as np

import lfbd

THRESHOLD = 0.005


def mode(trajectory: np.ndarray) -> str:
    """``left-first``, ``right-first`` or ``still`` of one ``(T, 2)`` trajectory."""
    velocity = trajectory[:, 1]
    moving = np.flatnonzero(np.abs(velocity) > THRESHOLD)
    if len(moving) == 0:
        return "still"
    return "left-first" if velocity[moving[0]] < 0 else "right-first"


def main(path: str) -> None:
    run = lfbd.load_run(path)
    demos = Counter(mode(t) for t in run.demos)
    elites = Counter(mode(t) for t in run.valid_trajectories())
    print(f"{'mode':12} {'demonstrations':>14} {'valid elites':>12}")
    for name in ("left-first", "right-first", "still"):
        print(f"{name:12} {demos[name]:14d} {elites[name]:12d}")
    print(f"{'all':12} {sum(demos.values()):14d} {sum(elites.values()):12d}")


if __name__ == "__main__":
    main(sys.argv[1])
