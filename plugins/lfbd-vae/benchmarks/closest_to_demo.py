"""Post-hoc search for new demonstrations: VAE codes against GMM codes (Fig. 10).

For held-out demonstrations (new Bezier paths, not in the training set), the 5
elites whose code is closest to the demonstration's code (Alg. 3), in the
``planning-multimodal`` archive (top-m GMM codes) and in the
``planning-multimodal-vae`` archive (VAE posterior means): the mean point-wise
distance from the demonstration to each match's trajectory, against the median
valid elite. Trains both runs at the paper's budget unless ``--gmm-run`` /
``--vae-run`` name existing run folders.

    python plugins/lfbd-vae/benchmarks/closest_to_demo.py
    python plugins/lfbd-vae/benchmarks/closest_to_demo.py --quick   # small runs (CI)
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

import lfbd
from lfbd.envs import PlanningEnvironment
from lfbd.trajectories import resample
from lfbd.views import demo_distances, search

#: Small budgets of --quick: the same steps in seconds.
QUICK = [
    "evaluations=3000",
    "initial_samples=1000",
    "archive.centroids=200",
    "archive.samples=5000",
]


def _run(
    name: str, folder: str | None, out: Path, overrides: list[str] | None = None
) -> lfbd.Run:
    if folder is not None:
        return lfbd.load_run(folder)
    if overrides and name.endswith("-vae"):
        overrides = [*overrides, "encoder.iterations=300"]
    elif overrides:  # the top-m run has a hashed archive: no centroids
        overrides = overrides[:2]
    lfbd.run(name, out=out / name, overrides=overrides, overwrite=True, progress=False)
    return lfbd.load_run(out / name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gmm-run", default=None)
    parser.add_argument("--vae-run", default=None)
    parser.add_argument("--out", default="runs/closest-to-demo")
    parser.add_argument("--held-out-seed", type=int, default=123)
    parser.add_argument("--held-out", type=int, default=3, help="demos per side")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="3000-evaluation runs in a temporary folder, a 300-step VAE",
    )
    args = parser.parse_args()
    overrides = QUICK if args.quick else None
    out = Path(tempfile.mkdtemp()) if args.quick else Path(args.out)
    runs = {
        "gmm-topm": _run("planning-multimodal", args.gmm_run, out, overrides),
        "vae": _run("planning-multimodal-vae", args.vae_run, out, overrides),
    }
    held_out = PlanningEnvironment(
        demo_seed=args.held_out_seed, n_demos_per_side=args.held_out
    ).demos()
    sides = runs["gmm-topm"].environment.modes(held_out)
    results: dict[str, list[dict]] = {}
    print("| encoder | held-out demo | side | 5 closest by code | median valid elite |")
    print("|---|---|---|---|---|")
    for encoder, run in runs.items():
        valid = resample(run.valid_trajectories())
        for k, demo in enumerate(held_out):
            found = search.closest_to_demo(run, demo, n=5)
            query = resample([demo])[0]
            closest = demo_distances(query, resample(search.trajectories(run, found)))
            median = float(np.median(demo_distances(query, valid)))
            results.setdefault(encoder, []).append(
                {
                    "demo": k,
                    "side": str(sides[k]),
                    "closest": closest.tolist(),
                    "median_valid": median,
                }
            )
            shown = ", ".join(f"{d:.2f}" for d in closest)
            print(f"| {encoder} | {k} | {sides[k]} | {shown} | {median:.2f} |")
    for encoder, rows in results.items():
        mean = np.mean([np.mean(r["closest"]) for r in rows])
        print(f"{encoder}: mean distance of the 5 matches {mean:.2f}")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
