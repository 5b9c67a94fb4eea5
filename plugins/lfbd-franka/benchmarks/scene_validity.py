"""How much of the policy space the Franka scene leaves valid, scene by scene.

The paper's Franka archive is 81 % valid, our hashed one 9 %. The paper gives neither
its cube's size nor the tool's height above the table; this measures what they do to the
share of uniformly drawn policies (θ ∈ [0, 1]^6, the same ``--n`` for every scene)
whose rollout is valid: the shipped scene (a 12 × 12 × 20 cm cube, the tool 8 cm above
the table), a cube half as large, the tool above the cube, and both. Prints each
scene's valid share, draws ``--figure`` (the valid share per scene, and the tool's
paths of the shipped scene, valid and not), then one JSON line::

    python plugins/lfbd-franka/benchmarks/scene_validity.py            # 2000 policies
    python plugins/lfbd-franka/benchmarks/scene_validity.py --quick    # 40 (CI)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from lfbd.utils import backend
from lfbd_franka import FrankaEnvironment

#: name -> (cube half extents in m, tool height above the table in m)
SCENES = {
    "shipped: 12 x 12 x 20 cm cube, tool at 8 cm": ((0.06, 0.06, 0.10), 0.08),
    "cube 6 x 6 x 10 cm, tool at 8 cm": ((0.03, 0.03, 0.05), 0.08),
    "12 x 12 x 20 cm cube, tool at 30 cm": ((0.06, 0.06, 0.10), 0.30),
    "cube 6 x 6 x 10 cm, tool at 20 cm": ((0.03, 0.03, 0.05), 0.20),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="policies per scene")
    parser.add_argument("--figure", default=None, help="PNG to draw (default: none)")
    parser.add_argument("--quick", action="store_true", help="40 policies (seconds)")
    args = parser.parse_args()
    if args.quick:
        args.n = 40
    params = np.random.default_rng(0).uniform(0.0, 1.0, (args.n, 6))
    shares: dict[str, float] = {}
    shipped = None
    for name, (half_extents, height) in SCENES.items():
        env = FrankaEnvironment(
            n_demos=2, cube_half_extents=half_extents, height=height
        )
        start = time.perf_counter()
        rollouts = env.evaluate(params)
        seconds = time.perf_counter() - start
        shares[name] = float(np.mean(rollouts.valid))
        print(
            f"{shares[name]:6.1%} valid  {name}  ({args.n} policies, {seconds:.0f} s)"
        )
        if shipped is None:
            shipped = (env, rollouts)
    if args.figure:
        _draw(Path(args.figure), shares, *shipped)
    print(json.dumps({"n": args.n, "valid_share": shares}))


def _draw(path: Path, shares: dict[str, float], env, rollouts) -> None:
    import matplotlib

    matplotlib.use(backend())
    import matplotlib.pyplot as plt

    fig, (bars, paths) = plt.subplots(
        1, 2, figsize=(12, 4.8), gridspec_kw={"width_ratios": [1.3, 1]}
    )
    names = list(shares)
    rows = np.arange(len(names))
    values = [100 * shares[n] for n in names]
    bars.barh(rows, values, color="C0")
    for row, value in zip(rows, values, strict=True):
        bars.text(value + 1, row, f"{value:.1f} %", va="center", fontsize=9)
    bars.set_yticks(rows, [n.replace(", ", ",\n") for n in names], fontsize=9)
    bars.invert_yaxis()
    bars.set_xlim(0, 112)
    bars.set_xlabel(f"valid policies among {len(rollouts.valid)} drawn uniformly (%)")
    bars.set_title("A. valid share of the policy space, per scene")
    env.plot_background(paths)
    valid = np.flatnonzero(rollouts.valid)[:300]
    not_valid = np.flatnonzero(~rollouts.valid)[:300]
    for i in not_valid:  # the valid ones drawn last, on top
        paths.plot(*rollouts.states[i][:, :2].T, lw=0.4, alpha=0.35, color="C3")
    for i in valid:
        paths.plot(*rollouts.states[i][:, :2].T, lw=0.9, alpha=0.9, color="C2")
    paths.set_xlabel(env.state_label(0))
    paths.set_ylabel(env.state_label(1))
    paths.set_aspect("equal")
    paths.set_title(
        f"B. shipped scene, tool paths: {len(valid)} valid (green),\n"
        f"{len(not_valid)} of the {int((~rollouts.valid).sum())} not valid (red)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
