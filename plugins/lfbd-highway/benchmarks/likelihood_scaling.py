"""How the mixture's state scaling and covariance floor change the highway likelihoods.

Takes a finished highway run, re-fits its encoder on the run's demonstrations with
``standardize`` off and on and several ``reg_covar`` values, scores the run's valid
elites (re-driven on the twin) and the demonstrations, and prints, per setting, the
demonstrations' smallest and median average log-likelihood, the elites' median and
largest, and the share of valid elites "beyond the demonstrations" (less likely than
every demonstration, as ``lfbd analyse`` counts them)::

    python plugins/lfbd-highway/benchmarks/likelihood_scaling.py runs/highway-multimodal
    python plugins/lfbd-highway/benchmarks/likelihood_scaling.py --quick   # its own
                                                  # small run (CI)

The last line is the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

import lfbd
from lfbd.envs import EnvironmentSpec
from lfbd.registry import _plugins as plugins


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", help="a finished highway run folder")
    parser.add_argument(
        "--reg-covar", type=float, nargs="+", default=[1e-6, 1e-3, 1e-2, 1e-1]
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="without RUN: a 2000-evaluation highway-multimodal run of its own",
    )
    args = parser.parse_args()
    if args.run is None:
        if not args.quick:
            parser.error("give a finished highway run folder (or --quick)")
        args.run = str(Path(tempfile.mkdtemp()) / "highway-multimodal")
        lfbd.run(
            "highway-multimodal",
            overrides=["evaluations=2000", "initial_samples=1000", "constraints=[]"],
            out=args.run,
            progress=False,
        )
    run = lfbd.load_run(args.run)
    section = run.config.environment
    twin = EnvironmentSpec(section.name, {**section.kwargs, "simulator": "twin"}).make()
    elites = run.archive.data("solution")[run.archive.data("valid")]
    states = twin.evaluate(elites).states
    demos = run.demos
    encoder = run.config.encoder
    factory = plugins.load("encoders", encoder.name)
    rows = []
    print(f"{len(elites)} valid elites of {args.run}, {len(demos)} demonstrations")
    for standardize in (False, True):
        for reg_covar in args.reg_covar:
            settings = {"standardize": standardize, "reg_covar": reg_covar}
            fitted = factory(**{**encoder.kwargs, **settings}).fit(demos)
            demo_ll = fitted.log_likelihood(demos)
            elite_ll = fitted.log_likelihood(states)
            row = {
                "standardize": standardize,
                "reg_covar": reg_covar,
                "demo_ll_min": float(demo_ll.min()),
                "demo_ll_median": float(np.median(demo_ll)),
                "elite_ll_median": float(np.median(elite_ll)),
                "elite_ll_max": float(elite_ll.max()),
                "beyond_demonstrations": float(np.mean(elite_ll < demo_ll.min())),
            }
            rows.append(row)
            print(
                f"standardize={standardize!s:<5} reg_covar={reg_covar:<6g} "
                f"demos: min {row['demo_ll_min']:7.2f}, median "
                f"{row['demo_ll_median']:6.2f}; elites: median "
                f"{row['elite_ll_median']:7.2f}, max {row['elite_ll_max']:6.2f}; "
                f"beyond the demonstrations {row['beyond_demonstrations']:.1%}"
            )
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
