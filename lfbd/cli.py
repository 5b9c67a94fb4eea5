"""The ``lfbd`` command line.

::

    lfbd run planning-multimodal --set evaluations=20000 --seed 1 --out runs/demo
    lfbd render runs/highway-multimodal --elite 0
    lfbd plugins
    lfbd experiments
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from lfbd import plugins

__all__ = ["main"]

EXIT_BAD_INPUT = 2


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lfbd",
        description="Learning a repertoire of policies from behaviourally diverse "
        "demonstrations (LfBD).",
    )
    parser.add_argument(
        "--debug", action="store_true", help="show full tracebacks on errors"
    )
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run one experiment")
    run.add_argument(
        "config", help="a YAML file or an experiment name (see `lfbd experiments`)"
    )
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key, e.g. --set encoder.m=4 (repeatable)",
    )
    run.add_argument("--seed", type=int, default=None, help="replace the config's seed")
    run.add_argument("--out", default=None, help="run folder (default runs/<name>)")
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    run.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="roll out on N Ray actors (sets evaluator.name=ray)",
    )
    run.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="join the Ray cluster at ADDR ('auto', 'host:port' or 'ray://host:port') "
        "instead of starting an embedded one (sets evaluator.name=ray)",
    )

    render = commands.add_parser("render", help="write a GIF of one elite's rollout")
    render.add_argument("run_dir", help="a run folder written by `lfbd run`")
    render.add_argument(
        "--elite",
        type=int,
        default=0,
        metavar="N",
        help="the elite with the N-th highest reward (0: the best)",
    )
    render.add_argument(
        "--valid-only", action="store_true", help="rank valid elites only"
    )
    render.add_argument(
        "--out", default=None, help="GIF path (default RUN/elite-N.gif)"
    )
    render.add_argument("--fps", type=float, default=10.0)

    commands.add_parser("plugins", help="list every plugin name and its distribution")
    commands.add_parser("experiments", help="list the shipped experiment configs")
    return parser


def _cmd_run(args: argparse.Namespace) -> int:
    from lfbd.runner import run

    overrides = list(args.overrides)
    if args.workers is not None or args.ray_address is not None:
        overrides.append("evaluator.name=ray")
    if args.workers is not None:
        overrides.append(f"evaluator.workers={args.workers}")
    if args.ray_address is not None:
        overrides.append(f"evaluator.address={args.ray_address}")
    result = run(
        args.config,
        overrides=overrides,
        out=args.out,
        seed=args.seed,
        progress=not args.no_progress,
    )
    print(json.dumps(result.summary, indent=2))
    print(f"Run folder: {result.path}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lfbd.animation import render_elite
    from lfbd.runner import load_run

    run = load_run(args.run_dir)
    out = Path(args.out) if args.out else Path(args.run_dir) / f"elite-{args.elite}.gif"
    try:
        render_elite(run, args.elite, out, valid_only=args.valid_only, fps=args.fps)
    except NotImplementedError as error:
        raise ValueError(str(error)) from error
    print(f"Wrote {out}")
    return 0


def _cmd_plugins(_: argparse.Namespace) -> int:
    rows = [info for kind in plugins.GROUPS for info in plugins.describe(kind)]
    width = max((len(info.name) for info in rows), default=4)
    for kind in plugins.GROUPS:
        print(f"{kind}:")
        for info in plugins.describe(kind):
            print(f"  {info.name:<{width}}  {info.distribution:<20}  {info.target}")
    return 0


def _cmd_experiments(_: argparse.Namespace) -> int:
    from lfbd.config import experiment_names

    for name, path in experiment_names().items():
        print(f"{name:<32} {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the CLI; returns the exit code (2 for bad input)."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    handlers = {
        "run": _cmd_run,
        "render": _cmd_render,
        "plugins": _cmd_plugins,
        "experiments": _cmd_experiments,
    }
    from lfbd.config import ConfigError
    from lfbd.evaluators import EvaluationError

    try:
        return handlers[args.command](args)
    except (
        ConfigError,
        plugins.PluginError,
        EvaluationError,
        ValueError,
        FileNotFoundError,
    ) as error:
        if args.debug:
            raise
        print(f"lfbd: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("lfbd: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
