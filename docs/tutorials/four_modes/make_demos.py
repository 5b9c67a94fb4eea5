"""Twelve demonstrations in four modes for the planning task (the paper's App. A.7).

Paths from the start (-4, 0) to the goal (4, 0) around the obstacle at the origin,
built from sines and cosines: with ``t`` from 0 to 1 along the path,

    x = -4 + 8 t,    y = side * a * sin(pi t) * (1 + skew * cos(pi t))

``side`` is +1 (above the obstacle) or -1 (below); ``skew`` +0.6 puts the bulge early
(near the start), -0.6 late (near the goal). Early and late paths on the same side
cross each other above (or below) the obstacle, at x = 0. Three amplitudes ``a`` per
mode give 12 demonstrations of 50 states each, all checked collision-free with the
planning environment's own scoring.

    python make_demos.py demos.npz
"""

from __future__ import annotations

import sys

import numpy as np

from lfbd.envs import make

MODES = {
    "above-early": (+1, +0.6),
    "above-late": (+1, -0.6),
    "below-early": (-1, +0.6),
    "below-late": (-1, -0.6),
}
AMPLITUDES = (2.2, 2.8, 3.4)
N_STATES = 50


def path(side: float, skew: float, amplitude: float) -> np.ndarray:
    """``(N_STATES, 2)`` points of one demonstration."""
    t = np.linspace(0.0, 1.0, N_STATES)
    y = side * amplitude * np.sin(np.pi * t) * (1 + skew * np.cos(np.pi * t))
    return np.stack([-4 + 8 * t, y], axis=1)


def main(out: str) -> None:
    demos = {
        f"{mode}_{i}": path(side, skew, amplitude)
        for mode, (side, skew) in MODES.items()
        for i, amplitude in enumerate(AMPLITUDES)
    }
    _, valid, _ = make("planning").score(np.stack(list(demos.values())))
    if not valid.all():
        raise RuntimeError("a demonstration collides with the obstacle")
    np.savez(out, **demos)
    print(f"{len(demos)} demonstrations in {len(MODES)} modes -> {out}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "demos.npz")
