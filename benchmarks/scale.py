"""A big planning archive: peak memory of the run, its checkpoint size and the time to
load it back.

Runs planning-multimodal with 10^6 evaluations (targets: >= 10^5 elites, peak resident
memory <= 2 GiB) in a child process, with one checkpoint written one batch before the
end and kept, then times ``lfbd.load_run`` on the result (target <= 5 s). Prints a table
and one JSON line::

    python benchmarks/scale.py
    python benchmarks/scale.py --quick   # 10^4 evaluations: the same steps (CI)
"""

from __future__ import annotations

import resource
import tempfile
import time
import zlib
from pathlib import Path

from _common import arguments, planning_run_in_child, print_json


def main() -> None:
    parser = arguments(__doc__, quick="10^4 evaluations (seconds)")
    parser.add_argument("--evaluations", type=int, default=1_000_000)
    parser.add_argument("--out", default=None, help="run folder (default: a temp dir)")
    args = parser.parse_args()
    if args.quick:
        args.evaluations = 10_000

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "scale"
        iterations = args.evaluations // 1000  # batch_size 1000
        figures = planning_run_in_child(
            out,
            [
                f"evaluations={args.evaluations}",
                f"checkpoint.every_iterations={iterations - 1}",
                "checkpoint.keep_after_completion=true",
            ],
        )
        import lfbd

        start = time.perf_counter()
        loaded = lfbd.load_run(out)
        figures["load_run_s"] = time.perf_counter() - start
        figures["loaded_elites"] = len(loaded.archive)
        figures["archive_file_mib"] = (out / "archive.npz").stat().st_size / 2**20
        (checkpoint,) = (out / "checkpoints").glob("checkpoint-*.pkl")
        figures["checkpoint_file_mib"] = checkpoint.stat().st_size / 2**20
        payload = checkpoint.read_bytes().partition(b"\n")[2]
        figures["checkpoint_uncompressed_mib"] = len(zlib.decompress(payload)) / 2**20
        figures["loader_peak_rss_mib"] = (
            resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        )
    figures["evaluations"] = args.evaluations
    rows = [
        ("evaluations", f"{args.evaluations:,}", ""),
        ("elites", f"{figures['elites']:,}", ">= 100,000"),
        ("valid elites", f"{figures['valid_elites']:,}", ""),
        ("run wall time", f"{figures['run_wall_s']:.1f} s", ""),
        ("run peak RSS", f"{figures['peak_rss_mib']:.0f} MiB", "<= 2048 MiB"),
        ("archive.npz", f"{figures['archive_file_mib']:.1f} MiB", ""),
        ("checkpoint", f"{figures['checkpoint_file_mib']:.1f} MiB", ""),
        (
            "  uncompressed",
            f"{figures['checkpoint_uncompressed_mib']:.1f} MiB",
            "",
        ),
        ("lfbd.load_run", f"{figures['load_run_s']:.2f} s", "<= 5 s"),
    ]
    for name, value, target in rows:
        print(f"| {name:<16} | {value:>14} | {target:>12} |")
    print_json(figures)


if __name__ == "__main__":
    main()
