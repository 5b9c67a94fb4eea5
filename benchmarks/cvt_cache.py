"""The paper profile's CVT archive with its centroids cached: ``lfbd run
planning-multimodal`` with the hashed archive (the default), and with ``archive: {name:
cvt, centroids: 10000}`` once with an empty centroid cache (the k-means runs) and then
with it warm. Each is a fresh process, timed whole; median and spread of ``--repeats``.
Target: a warm CVT run within 2 s of a hashed one. Prints a table and one JSON line::

    python benchmarks/cvt_cache.py
    python benchmarks/cvt_cache.py --quick   # 500 centroids, 2000 evaluations (CI)
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import arguments, seconds


def timed(overrides: list[str], out: Path, cache: Path) -> float:
    command = [sys.executable, "-m", "lfbd.cli", "run", "planning-multimodal"]
    command += [arg for item in overrides for arg in ("--set", item)]
    command += ["--out", str(out), "--overwrite", "--no-progress"]
    env = {**os.environ, "LFBD_CACHE_DIR": str(cache)}
    return seconds(
        lambda: subprocess.run(command, check=True, capture_output=True, env=env)
    )


def main() -> None:
    parser = arguments(
        __doc__, quick="500 centroids, 2000 evaluations, once (seconds)", repeats=3
    )
    args = parser.parse_args()
    centroids = 500 if args.quick else 10_000
    budget = ["evaluations=2000", "initial_samples=1000"] if args.quick else []
    repeats = 1 if args.quick else args.repeats
    cvt = [*budget, f"archive={{name: cvt, centroids: {centroids}}}"]
    with tempfile.TemporaryDirectory(prefix="lfbd-cvt-bench-") as scratch:
        root = Path(scratch)
        timed(budget, root / "warm-up", root / "unused")  # numba's kernel cache
        times: dict[str, list[float]] = {"hashed": [], "cvt cold": [], "cvt warm": []}
        for i in range(repeats):
            times["hashed"].append(timed(budget, root / "run", root / "unused"))
            cold = root / f"cache-{i}"  # empty: the k-means runs and is stored
            times["cvt cold"].append(timed(cvt, root / "run", cold))
            times["cvt warm"].append(timed(cvt, root / "run", cold))
    median = {name: statistics.median(values) for name, values in times.items()}
    print(f"{'archive':<10} {'median s':>9} {'min s':>7} {'max s':>7}")
    for name, values in times.items():
        print(
            f"{name:<10} {median[name]:>9.2f} {min(values):>7.2f} {max(values):>7.2f}"
        )
    gap = median["cvt warm"] - median["hashed"]
    print(f"warm CVT - hashed: {gap:.2f} s (target <= 2 s); centroids {centroids}")
    print(
        json.dumps(
            {
                "centroids": centroids,
                "repeats": repeats,
                "seconds": times,
                "median_s": median,
                "warm_minus_hashed_s": gap,
            }
        )
    )


if __name__ == "__main__":
    main()
