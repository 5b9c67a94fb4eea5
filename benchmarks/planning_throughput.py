"""Throughput of the planning experiment: the fast path against the reference path.

Measures, in one process on this machine:

- the whole ``planning-multimodal`` run at the paper's budget (10^4 initial samples,
  10^5 evaluations, K=20, m=6, hashed archive, Gaussian emitter), excluding
  interpreter start and imports, with the fast encoder (median of ``--repeats`` runs
  after one warm-up that compiles the numba kernels), and the same run with the
  reference encoder that sends one trajectory at a time through sklearn's
  ``predict`` and ``score``;
- whether both runs give the same archive;
- the encoder alone on 10^5 planning trajectories (codes and log-likelihoods);
- hashed-archive ``add`` of batches of 10^4 six-dimensional codes into an archive
  already holding 10^4 elites (half the batch hits existing cells);
- the peak resident memory of the process after the fast runs.

It prints a table and, last, one JSON line with every figure::

    python benchmarks/planning_throughput.py
    python benchmarks/planning_throughput.py --evaluations 20000   # a quick look
    python benchmarks/planning_throughput.py --quick   # seconds: CI's check
"""

from __future__ import annotations

import math
import resource
import statistics
import time

import numpy as np
from _common import arguments, per_second, print_json, repeated, seconds

import lfbd
from lfbd.archives import hashed
from lfbd.encoders import GMMTopMEncoder, MeasureSpace
from lfbd.envs import make
from lfbd.store import EXTRA_FIELDS


def _run(
    evaluations: int, backend: str, initial_samples: int = 10_000
) -> tuple[float, lfbd.Run]:
    overrides = [
        f"evaluations={evaluations}",
        f"initial_samples={initial_samples}",
        f"encoder.backend={backend}",
    ]
    start = time.perf_counter()
    result = lfbd.run(
        "planning-multimodal", overrides=overrides, progress=False, save=False
    )
    return time.perf_counter() - start, result


def _same_archive(a: lfbd.Run, b: lfbd.Run) -> bool:
    da, db = a.archive.data(), b.archive.data()
    if len(da["index"]) != len(db["index"]):
        return False
    oa, ob = np.argsort(da["index"]), np.argsort(db["index"])
    exact = all(
        np.array_equal(da[f][oa], db[f][ob])
        for f in ("solution", "objective", "measures", "valid")
    )
    close = np.allclose(
        da["log_likelihood"][oa], db["log_likelihood"][ob], rtol=0, atol=1e-9
    )
    return bool(exact and close)


def _encode_rate(n: int, repeats: int) -> tuple[float, float]:
    env = make("planning")
    demos = env.demos()
    rng = np.random.default_rng(0)
    states = env.evaluate(rng.uniform(-5, 5, size=(n, env.param_dim))).states
    rates = {}
    for backend, count in (("numba", n), ("sklearn", min(n, 2000))):
        encoder = GMMTopMEncoder(n_components=20, m=6, backend=backend).fit(demos)
        batch = states if count == n else [states[i] for i in range(count)]
        encoder.encode_and_score(batch)  # warm-up (numba compile or cache load)
        times = repeated(
            lambda: encoder.encode_and_score(batch),  # noqa: B023  called here
            repeats if backend == "numba" else 1,
        )
        rates[backend] = per_second(count, times)
    return rates["numba"], rates["sklearn"]


def _add_rate(batch: int, prefill: int, repeats: int) -> float:
    k, m = 20, 6
    space = MeasureSpace(np.full(m, -1.0), np.full(m, k - 1.0), True, math.perm(k, m))
    rng = np.random.default_rng(0)

    def codes(n: int) -> np.ndarray:
        return np.argsort(rng.random((n, k)), axis=1)[:, :m].astype(np.float64)

    def fields(n: int) -> dict[str, np.ndarray]:
        # every extra field a run's archive stores (EXTRA_FIELDS), as a run fills it
        return {
            "valid": rng.random(n) < 0.5,
            "log_likelihood": rng.normal(size=n),
            "rollout_seed": rng.integers(0, 2**63, size=n, dtype=np.uint64),
        }

    archive = hashed(
        solution_dim=6, measure_space=space, extra_fields=EXTRA_FIELDS, seed=0
    )
    archive.add(
        rng.normal(size=(prefill, 6)),
        rng.normal(size=prefill),
        codes(prefill),
        **fields(prefill),
    )
    times = []
    for _ in range(repeats):
        existing = archive.data("measures")[rng.integers(0, len(archive), batch // 2)]
        measures = np.concatenate([existing, codes(batch - batch // 2)])
        args = (rng.normal(size=(batch, 6)), rng.normal(size=batch), measures)
        extra = fields(batch)
        times.append(seconds(lambda: archive.add(*args, **extra)))  # noqa: B023
    return per_second(batch, times)


def main() -> None:
    parser = arguments(
        __doc__,
        quick="seconds, the same code paths and output (CI runs it so it cannot rot)",
        repeats=3,
    )
    parser.add_argument("--evaluations", type=int, default=100_000)
    args = parser.parse_args()
    scale = 10 if args.quick else 1
    initial = 10_000
    if args.quick:
        args.evaluations, args.repeats, initial = 4_000, 1, 2_000

    _run(args.evaluations, "numba", initial)  # warm-up: numba compile / cache load
    fast = [_run(args.evaluations, "numba", initial) for _ in range(args.repeats)]
    wall = statistics.median(t for t, _ in fast)
    peak_rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    fast_run = fast[0][1]
    reference_wall, reference_run = _run(args.evaluations, "sklearn", initial)
    encode_per_s, reference_encode_per_s = _encode_rate(100_000 // scale, 5)
    add_per_s = _add_rate(10_000 // scale, 10_000 // scale, 9)

    figures = {
        "evaluations": args.evaluations,
        "wall_s": wall,
        "wall_s_runs": [t for t, _ in fast],
        "reference_wall_s": reference_wall,
        "speedup": reference_wall / wall,
        "same_archive": _same_archive(fast_run, reference_run),
        "archive_size": len(fast_run.archive),
        "encode_per_s": encode_per_s,
        "reference_encode_per_s": reference_encode_per_s,
        "archive_add_per_s": add_per_s,
        "peak_rss_mib": peak_rss_mib,
    }
    rows = [
        ("full run, fast path (median)", f"{wall:.2f} s", "<= 3 s"),
        ("full run, reference path", f"{reference_wall:.1f} s", ""),
        ("speed-up", f"{figures['speedup']:.0f}x", ">= 15x"),
        ("same archive (fast vs reference)", str(figures["same_archive"]), "True"),
        ("encoder, fast (traj/s)", f"{encode_per_s:,.0f}", ">= 200,000"),
        ("encoder, reference (traj/s)", f"{reference_encode_per_s:,.0f}", ""),
        (
            f"hashed add, {10_000 // scale} batch (sol/s)",
            f"{add_per_s:,.0f}",
            ">= 500,000",
        ),
        ("peak RSS (MiB)", f"{peak_rss_mib:.0f}", "<= 1024"),
    ]
    print(f"planning-multimodal, {args.evaluations} evaluations")
    print(f"| {'figure':<34} | {'measured':>12} | {'target':>11} |")
    print(f"|{'-' * 36}|{'-' * 14}|{'-' * 13}|")
    for name, value, target in rows:
        print(f"| {name:<34} | {value:>12} | {target:>11} |")
    print_json(figures)


if __name__ == "__main__":
    main()
