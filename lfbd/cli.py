"""The ``lfbd`` command line.

```console
lfbd run planning-multimodal --set evaluations=20000 --seed 1 --out runs/demo
lfbd render runs/highway-multimodal --elite 0
lfbd search runs/planning-multimodal --constraint planning-second-obstacle
lfbd search runs/planning-multimodal --match-demo demo.csv --n 5
lfbd search runs/planning-multimodal --likelihood most --n 10
lfbd analyse runs/planning-multimodal
lfbd plot runs/planning-multimodal
lfbd export runs/planning-multimodal --valid-only
lfbd ablate encodings --seeds 0 1 --set evaluations=20000
lfbd reproduce --quick --out reproduce-quick
lfbd plugins
lfbd experiments
```

"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lfbd import plugins
from lfbd.layout import RunLayout

__all__ = ["main"]

EXIT_BAD_INPUT = 2
#: ``lfbd ablate``: some runs failed or some cells were skipped.
EXIT_RUNS_FAILED = 1


def _version() -> str:
    from lfbd import __version__

    return f"lfbd {__version__}"


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lfbd",
        description="Learning a repertoire of policies from behaviourally diverse "
        "demonstrations (LfBD).",
    )
    parser.add_argument(
        "--debug", action="store_true", help="show full tracebacks on errors"
    )
    parser.add_argument("--version", action="version", version=_version())
    commands = parser.add_subparsers(dest="command", required=True)
    trusting = argparse.ArgumentParser(add_help=False)
    trusting.add_argument(
        "--allow-import-targets",
        action="store_true",
        help="let the config name 'package.module:Attr' import targets besides "
        "registered plugins (only for files you wrote yourself: importing runs code)",
    )

    _add_run(commands, trusting)
    _add_render(commands, trusting)
    _add_search(commands, trusting)
    _add_run_folder_outputs(commands, trusting)
    _add_ablate(commands, trusting)
    _add_reproduce(commands)
    _add_convert(commands)
    commands.add_parser("plugins", help="list every plugin name and its distribution")
    commands.add_parser("experiments", help="list the shipped experiment configs")
    for name, distribution in plugins.available("commands").items():
        if name in commands.choices:  # a plugin cannot replace a core command
            continue
        commands.add_parser(
            name,
            help=f"(from {distribution}) run `lfbd {name} --help` for its options",
            add_help=False,
        )
    return parser


def _add_run(commands: Any, trusting: argparse.ArgumentParser) -> None:
    """``lfbd run``: one experiment, or the continuation of one."""
    run = commands.add_parser("run", help="run one experiment", parents=[trusting])
    run.add_argument(
        "config",
        nargs="?",
        default=None,
        help="a YAML file or an experiment name (see `lfbd experiments`)",
    )
    run.add_argument(
        "--resume",
        default=None,
        metavar="RUN_DIR",
        help="continue the run in RUN_DIR from its newest checkpoint",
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
        "--json",
        action="store_true",
        help="print the run's whole summary as JSON (for scripts) instead of where to "
        "look next",
    )
    run.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="with --resume: open a checkpoint that your key did not sign (another "
        "user's or machine's); unpickling it can run any code it holds",
    )
    run.add_argument(
        "--overwrite",
        action="store_true",
        help="empty the run folder first when it holds an earlier lfbd run",
    )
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


def _add_render(commands: Any, trusting: argparse.ArgumentParser) -> None:
    """``lfbd render``: a GIF of one elite."""
    render = commands.add_parser(
        "render", help="write a GIF of one elite's rollout", parents=[trusting]
    )
    render.add_argument("run_dir", help="a run folder written by `lfbd run`")
    render.add_argument(
        "--elite",
        type=int,
        default=0,
        metavar="N",
        help="the elite with the N-th highest reward (0: the best)",
    )
    render.add_argument(
        "--index",
        type=int,
        default=None,
        metavar="I",
        help="the elite in archive cell I (the 'index' column of `lfbd search`)",
    )
    render.add_argument(
        "--valid-only", action="store_true", help="rank valid elites only"
    )
    render.add_argument(
        "--out", default=None, help="GIF path (default RUN/elite-N.gif)"
    )
    render.add_argument("--fps", type=float, default=10.0)


def _add_search(commands: Any, trusting: argparse.ArgumentParser) -> None:
    """``lfbd search``: the post-hoc searches (Alg. 3)."""
    search = commands.add_parser(
        "search", help="post-hoc search over a run's archive", parents=[trusting]
    )
    search.add_argument("run_dir", help="a run folder written by `lfbd run`")
    query = search.add_mutually_exclusive_group(required=True)
    query.add_argument(
        "--constraint",
        metavar="SPEC",
        help="elites still valid in this environment: a registry name such as "
        "planning-second-obstacle, an experiment's name such as franka-multimodal "
        "(the environment it runs), or a JSON/YAML mapping {name: ..., ...}",
    )
    query.add_argument(
        "--match-demo",
        metavar="FILE",
        help="elites closest to the state trajectory in FILE (.npy, .npz or .csv)",
    )
    query.add_argument(
        "--likelihood",
        choices=["most", "least"],
        help="the most or least likely elites",
    )
    search.add_argument(
        "--n",
        type=int,
        default=None,
        help="how many elites (default 5 for --match-demo, 10 for "
        "--likelihood, all for --constraint)",
    )
    search.add_argument(
        "--distance",
        default="encoder",
        choices=["encoder", "hamming", "euclidean"],
        help="how codes are compared (--match-demo): 'encoder' is the encoder's own "
        "distance (for the GMM encoders the mean Bhattacharyya distance between "
        "position-matched mixture components), 'hamming' the share of code "
        "positions that differ, 'euclidean' the straight-line distance, for "
        "continuous codes only (such as gmm-frequency's visitation fractions)",
    )
    search.add_argument(
        "--name",
        default=None,
        help="file name stem of this search's outputs (default: from the query); "
        "an existing name gets a numbered suffix, so no search overwrites another",
    )
    search.add_argument(
        "--all",
        dest="valid_only",
        action="store_false",
        help="search invalid elites too (--likelihood, --match-demo)",
    )
    search.add_argument(
        "--out", default=None, help="output folder (default RUN/search)"
    )
    search.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="--constraint: re-simulate on N Ray actors (an embedded Ray) instead "
        "of in this process",
    )


def _add_run_folder_outputs(commands: Any, trusting: argparse.ArgumentParser) -> None:
    """``lfbd analyse``, ``lfbd plot`` and ``lfbd export``: a saved run's outputs."""
    analyse = commands.add_parser(
        "analyse",
        help="demonstration coverage and modes of a run's archive",
        parents=[trusting],
    )
    analyse.add_argument("run_dir", help="a run folder written by `lfbd run`")

    plot = commands.add_parser(
        "plot", help="(re)draw a run's plots", parents=[trusting]
    )
    plot.add_argument("run_dir", help="a run folder written by `lfbd run`")

    export = commands.add_parser(
        "export",
        help="write a run's archive as a dataset of trajectories (.npz)",
        parents=[trusting],
    )
    export.add_argument("run_dir", help="a run folder written by `lfbd run`")
    export.add_argument(
        "--valid-only", action="store_true", help="keep the valid elites only"
    )
    export.add_argument(
        "--format",
        choices=["npz", "minari"],
        default="npz",
        help="plain numpy (default) or a Minari dataset (pip install 'lfbd[minari]')",
    )
    export.add_argument(
        "--out",
        default=None,
        help="npz: the file (default RUN/export/archive-dataset.npz); minari: the "
        "datasets folder (default RUN/export/minari)",
    )


def _add_ablate(commands: Any, trusting: argparse.ArgumentParser) -> None:
    """``lfbd ablate``: a sweep."""
    ablate = commands.add_parser(
        "ablate", help="run every (cell, seed) of a sweep", parents=[trusting]
    )
    ablate.add_argument("sweep", help="a sweep YAML file or a shipped sweep's name")
    ablate.add_argument(
        "--parallel",
        type=int,
        default=1,
        metavar="N",
        help="runs side by side: a process pool, or with --ray-address local the "
        "CPUs of an embedded Ray cluster",
    )
    ablate.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="run every (cell, seed) as a task on the Ray cluster at ADDR ('auto', "
        "'host:port', 'ray://host:port', or 'local' for an embedded one); results "
        "come back to this machine's sweep folder, a run whose node is lost is "
        "resubmitted (from its newest checkpoint)",
    )
    ablate.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key of every run (repeatable)",
    )
    ablate.add_argument(
        "--seeds", type=int, nargs="+", default=None, help="replace the sweep's seeds"
    )
    ablate.add_argument("--out", default=None, help="folder (default ablations/<name>)")
    ablate.add_argument(
        "--dry-run", action="store_true", help="list the runs without running them"
    )


def _add_reproduce(commands: Any) -> None:
    """``lfbd reproduce``: the paper's findings as checks."""
    repro = commands.add_parser(
        "reproduce",
        help="run the experiments behind the paper's findings and check each "
        "(DIR/report.md, DIR/findings.json)",
    )
    repro.add_argument(
        "--quick",
        action="store_true",
        help="small budgets (minutes); checks the findings that already hold there",
    )
    repro.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="ID",
        help="findings to check (F1 ...)",
    )
    repro.add_argument(
        "--out",
        default="reproduce",
        metavar="DIR",
        help="folder of the runs (reused by a later call), report.md and "
        "findings.json (default reproduce)",
    )
    repro.add_argument(
        "--parallel",
        type=int,
        default=1,
        metavar="N",
        help="runs side by side, as lfbd ablate --parallel",
    )
    repro.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="run on the Ray cluster at ADDR, as lfbd ablate --ray-address",
    )


def _add_convert(commands: Any) -> None:
    """``lfbd convert-run``: an old run folder's pickled encoder to JSON."""
    convert = commands.add_parser(
        "convert-run",
        help="rewrite the pickled encoder of a run folder from an older lfbd",
    )
    convert.add_argument("run_dir", help="a run folder you made yourself")
    convert.add_argument(
        "--trust-pickle",
        action="store_true",
        help="required: you vouch that you made this folder (unpickling can run code)",
    )


def _compact(value):
    """A summary without its per-demonstration lists (they stay in summary.json)."""
    if isinstance(value, dict):
        return {
            k: _compact(v) for k, v in value.items() if not k.startswith("per_demo")
        }
    return value


def _cmd_run(args: argparse.Namespace) -> int:
    from lfbd.overrides import Override, as_overrides
    from lfbd.runner import resume, run

    if args.resume is not None:
        if (
            args.config
            or args.overrides
            or args.seed is not None
            or args.out
            or args.overwrite
        ):
            raise ValueError(
                "--resume continues a run with its own config; give no config, "
                "--set, --seed, --out or --overwrite with it."
            )
        result = resume(
            args.resume,
            progress=not args.no_progress,
            trust_checkpoint=args.trust_checkpoint,
            allow_import_targets=args.allow_import_targets,
        )
        _report_run(result, as_json=args.json)
        return 0
    if args.config is None:
        raise ValueError("lfbd run needs a config (a YAML file or an experiment name).")
    if args.trust_checkpoint:
        raise ValueError("--trust-checkpoint goes with --resume only.")

    overrides = as_overrides(args.overrides, "--set")
    if args.workers is not None or args.ray_address is not None:
        flag = "--workers" if args.workers is not None else "--ray-address"
        overrides.append(Override("evaluator.name", "ray", source=flag))
    if args.workers is not None:
        overrides.append(
            Override("evaluator.workers", args.workers, source="--workers")
        )
    if args.ray_address is not None:
        overrides.append(
            Override("evaluator.address", args.ray_address, source="--ray-address")
        )
    result = run(
        args.config,
        overrides=overrides,
        out=args.out,
        seed=args.seed,
        progress=not args.no_progress,
        overwrite=args.overwrite,
        allow_import_targets=args.allow_import_targets,
    )
    _report_run(result, as_json=args.json)
    return 0


def _report_run(result: Any, *, as_json: bool) -> None:
    """What ``lfbd run`` prints: the summary as JSON for scripts, else the run's
    figures in one line and where to look next."""
    if as_json:
        print(json.dumps(_compact(result.summary), indent=2))
        return
    summary, path = result.summary, result.path
    figures = (
        f"{summary.get('total_solutions', 0):,} elites, "
        f"{summary.get('valid_solutions', 0):,} valid, from "
        f"{summary.get('evaluations', 0):,} evaluations in "
        f"{summary.get('wall_time_s', 0.0):.1f} s"
    )
    print(f"Run folder: {path}  ({figures})")
    plots = sorted(p.name for p in Path(path).glob("*.png"))
    if plots:
        print(f"  look at:   {', '.join(plots)}")
    print("  figures:   summary.json (lfbd run --json prints it)")
    print(f"  search:    lfbd search {path} --likelihood most --n 10")
    print(f"             lfbd search {path} --match-demo YOUR_DEMO.csv --n 5")
    print(f"  analyse:   lfbd analyse {path}")


def _cmd_render(args: argparse.Namespace) -> int:
    from lfbd.animation import render_elite
    from lfbd.run_folder import load_run

    run = load_run(args.run_dir, allow_import_targets=args.allow_import_targets)
    default = (
        f"elite-{args.elite}.gif" if args.index is None else f"index-{args.index}.gif"
    )
    out = Path(args.out) if args.out else Path(args.run_dir) / default
    try:
        render_elite(
            run,
            args.elite,
            out,
            valid_only=args.valid_only,
            fps=args.fps,
            index=args.index,
        )
    except NotImplementedError as error:
        raise ValueError(str(error)) from error
    print(f"Wrote {out}")
    return 0


def _cmd_search(args: argparse.Namespace) -> int:
    from lfbd import safe_yaml, search
    from lfbd.plots import plot_search
    from lfbd.run_folder import load_run, write_search_results

    if args.n is not None and args.n < 1:
        raise ValueError(f"--n must be at least 1, got {args.n}.")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}.")
    run = load_run(args.run_dir, allow_import_targets=args.allow_import_targets)
    out = Path(args.out) if args.out else RunLayout(args.run_dir).search
    query_states = None
    if args.constraint is not None:
        from lfbd.evaluators import RayEvaluator

        spec = search.constraint_spec(
            safe_yaml.load(args.constraint, "--constraint"),
            allow_import_targets=args.allow_import_targets,
        )
        evaluator = RayEvaluator(spec, workers=args.workers) if args.workers else None
        try:
            every, rollouts = search.resimulate_in(run, spec, evaluator=evaluator)
        finally:
            if evaluator is not None:
                evaluator.close()
        stem = f"constraint-{_slug(args.constraint)}"
        frame, written = search.write_constraint_results(
            run,
            spec,
            every,
            rollouts,
            out,
            _slug(args.name) if args.name else stem,
            label=args.constraint,
            n=args.n,
        )
        _print_found(frame, written[0].with_suffix(""))
        return 0
    if args.match_demo is not None:
        from lfbd.trajectory_files import load_trajectory

        query_states = load_trajectory(args.match_demo, run.environment.state_dim)
        frame = search.closest_to_demo(
            run,
            query_states,
            n=args.n or 5,
            distance=args.distance,
            valid_only=args.valid_only,
        )
        stem = f"match-demo-{_slug(Path(args.match_demo).stem)}"
        title = f"{len(frame)} elites closest to {args.match_demo}"
        values, label = frame["distance"].to_numpy(), f"{args.distance} distance"
    else:
        frame = search.by_likelihood(
            run,
            n=args.n or 10,
            most=args.likelihood == "most",
            valid_only=args.valid_only,
        )
        stem, title = (
            f"likelihood-{args.likelihood}",
            f"{args.likelihood} likely elites",
        )
        values = frame["log_likelihood"].to_numpy()
        label = run.encoder.score_label
    stem = write_search_results(out, _slug(args.name) if args.name else stem, frame)
    plot_search(
        run.environment,
        search.trajectories(run, frame, run.environment) if len(frame) else [],
        out / f"{stem}.png",
        values=values,
        value_label=label,
        query=query_states,
        title=title,
    )
    _print_found(frame, out / stem)
    return 0


def _print_found(frame: Any, stem: Path) -> None:
    """The first rows of a search's results and where they were written."""
    import numpy as np

    columns = ("index", "objective", "valid", "log_likelihood", "constraint_reward")
    shown = [c for c in (*columns, "distance") if c in frame.columns]
    with np.printoptions(precision=4):
        print(frame[shown].head(20).to_string(index=False))
    print(f"{len(frame)} elites; wrote {stem}.csv, .json and .png")


def _slug(text: str) -> str:
    """A file-name-safe version of ``text``."""
    import re

    return re.sub(r"[^A-Za-z0-9_.=+-]+", "_", text).strip("_.")[:80] or "query"


def _cmd_analyse(args: argparse.Namespace) -> int:
    from lfbd.steps import analyse

    result = analyse(args.run_dir, allow_import_targets=args.allow_import_targets)
    print(json.dumps(_compact(result), indent=2))
    print(f"Wrote {RunLayout(args.run_dir).analysis}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from lfbd.export import write_dataset, write_minari
    from lfbd.run_folder import RunFolder, load_run

    run = load_run(args.run_dir, allow_import_targets=args.allow_import_targets)
    with RunFolder.open(args.run_dir) as folder:
        if args.format == "minari":
            where = Path(args.out) if args.out else folder.layout.export_minari
            dataset_id = write_minari(run, where, valid_only=args.valid_only)
            print(
                f"Wrote Minari dataset {dataset_id!r} under {where}; load it with "
                f"MINARI_DATASETS_PATH={where} and minari.load_dataset({dataset_id!r})"
            )
            return 0
        default = folder.layout.export_dataset
        path = write_dataset(
            run, Path(args.out) if args.out else default, valid_only=args.valid_only
        )
    print(f"Wrote {path}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from lfbd.steps import plot

    for path in plot(args.run_dir, allow_import_targets=args.allow_import_targets):
        print(f"Wrote {path}")
    return 0


def _cmd_ablate(args: argparse.Namespace) -> int:
    from lfbd.ablation import load_sweep, plan, resolve, run_sweep

    sweep = load_sweep(args.sweep)
    overrides = list(args.overrides)
    if args.parallel < 1:
        raise ValueError(f"--parallel must be at least 1, got {args.parallel}.")
    if args.dry_run:
        planned = plan(sweep, args.out, args.seeds)
        cannot_run: dict[str, str] = {}  # cell label -> why (the same for every seed)
        for p in planned:
            if p.label not in cannot_run and not p.finished:
                outcome = resolve(sweep, p, overrides, args.allow_import_targets)
                cannot_run[p.label] = (
                    f"{outcome['status']}: {outcome['error']}"
                    if isinstance(outcome, dict)
                    else ""
                )
        to_run = 0
        for p in planned:
            state = "done" if p.finished else cannot_run[p.label] or "to run"
            to_run += state == "to run"
            print(f"{p.label} seed {p.seed} -> {p.path} ({state})")
        print(f"{len(planned)} runs, {to_run} to run")
        return 0
    results = run_sweep(
        sweep,
        out=args.out,
        seeds=args.seeds,
        overrides=overrides,
        parallel=args.parallel,
        allow_import_targets=args.allow_import_targets,
        ray_address=args.ray_address,
    )
    counts = results["status"].value_counts().to_dict()
    print(", ".join(f"{n} {s}" for s, n in counts.items()))
    problems = results[results["status"] != "done"]
    if len(problems):
        for _, row in problems.iterrows():
            print(
                f"lfbd: {row['cell']} seed {row['seed']} {row['status']}: "
                f"{row['error']}",
                file=sys.stderr,
            )
        return EXIT_RUNS_FAILED
    return 0


def _plugin_problem(kind: str, name: str) -> str:
    """What a listed plugin lacks, from packaging metadata (nothing imported)."""
    missing = plugins.missing_requirements(kind, name)
    return f"missing: {', '.join(missing)}" if missing else ""


def _cmd_convert_run(args: argparse.Namespace) -> int:
    from lfbd.legacy import convert_pickled_run

    if not args.trust_pickle:
        raise ValueError(
            "lfbd convert-run unpickles the folder's encoder.pkl, which runs any code "
            "it holds; pass --trust-pickle to confirm you made this folder yourself."
        )
    folder = convert_pickled_run(args.run_dir)
    print(f"Converted {folder}: encoder.pkl -> encoder.json + encoder.npz")
    return 0


def _cmd_plugins(_: argparse.Namespace) -> int:
    rows = [info for kind in plugins.GROUPS for info in plugins.describe(kind)]
    width = max((len(info.name) for info in rows), default=4)
    for kind in plugins.GROUPS:
        described = plugins.describe(kind)
        print(f"{kind}:" if described else f"{kind}: (none installed)")
        for info in described:
            problem = _plugin_problem(kind, info.name)
            mark = f"  [{problem}]" if problem else ""
            print(
                f"  {info.name:<{width}}  {info.distribution:<20}  {info.target}{mark}"
            )
    return 0


def _cmd_experiments(_: argparse.Namespace) -> int:
    from lfbd.ablation import load_sweep, plugins_not_installed, sweep_names
    from lfbd.config import experiment_names, load_config_tree, missing_plugins

    listings = (
        (
            "experiments (lfbd run NAME)",
            experiment_names(),
            "config",
            lambda path: missing_plugins(load_config_tree(path)),
        ),
        (
            "sweeps (lfbd ablate NAME)",
            sweep_names(),
            "sweep",
            lambda path: plugins_not_installed(load_sweep(path)),
        ),
    )
    for title, names, what, needs in listings:
        print(f"{title}:")
        for name, path in names.items():
            try:
                missing = needs(path)
            except ValueError as error:  # ConfigError included
                missing = [f"a valid {what}: {error}"]
            mark = f"  [needs {'; '.join(missing)}]" if missing else ""
            print(f"  {name:<32} {path}{mark}")
    return 0


def _is_bad_input(error: Exception) -> bool:
    """Whether ``error`` is one of lfbd's one-sentence refusals (exit code 2).

    The error classes are imported here, on the error path, so that the commands
    that need none of lfbd's heavy modules (``--help``, ``plugins``) stay fast.
    """
    if isinstance(error, ValueError | FileNotFoundError | plugins.PluginError):
        return True  # ConfigError, RunFolderError, OverrideError, ... included
    from lfbd.checkpoints import CheckpointError
    from lfbd.evaluators import EvaluationError

    return isinstance(error, CheckpointError | EvaluationError)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from lfbd.reproduce import reproduce

    if args.parallel < 1:
        raise ValueError(f"--parallel must be at least 1, got {args.parallel}.")
    records = reproduce(
        args.out,
        quick=args.quick,
        only=args.only,
        parallel=args.parallel,
        ray_address=args.ray_address,
    )
    failing = [r["id"] for r in records if r["holds"] is False]
    print(f"Report: {args.out}/report.md; findings: {args.out}/findings.json")
    if failing:
        print(f"lfbd: findings that do not hold: {', '.join(failing)}", file=sys.stderr)
        return EXIT_RUNS_FAILED
    return 0


#: The core commands (the parser's other subcommands come from plugins).
_HANDLERS = {
    "run": _cmd_run,
    "render": _cmd_render,
    "search": _cmd_search,
    "analyse": _cmd_analyse,
    "plot": _cmd_plot,
    "export": _cmd_export,
    "convert-run": _cmd_convert_run,
    "ablate": _cmd_ablate,
    "reproduce": _cmd_reproduce,
    "plugins": _cmd_plugins,
    "experiments": _cmd_experiments,
}


def _hide_plugin_arguments(
    argv: list[str], parser: argparse.ArgumentParser
) -> list[str]:
    """``argv`` up to a plugin command's name: what follows is the plugin's to
    parse (argparse would take its ``--help`` or options for lfbd's own)."""
    commands: dict[str, Any] = next(
        a.choices for a in parser._actions if isinstance(a.choices, dict)
    )
    for i, token in enumerate(argv):
        if token.startswith("-"):
            continue
        if token in commands and token not in _HANDLERS:
            return argv[: i + 1]
        break
    return argv


def _unrecognized(command: str, unknown: list[str]) -> str:
    """argparse's message for unknown arguments, plus, for the commands that take
    ``--set``, the override an unknown ``--option`` most likely meant."""
    message = f"unrecognized arguments: {' '.join(unknown)}"
    option = next((token for token in unknown if token.startswith("--")), None)
    if command not in ("run", "ablate") or option is None:
        return message
    import difflib

    from lfbd.config import ExperimentConfig

    key, _, value = option[2:].partition("=")
    if not value:
        after = unknown[unknown.index(option) + 1 :]
        value = after[0] if after and not after[0].startswith("-") else "VALUE"
    keys = list(ExperimentConfig.model_fields)
    close = difflib.get_close_matches(key.replace("-", "_"), keys, n=1, cutoff=0.5)
    if close:
        return f"{message}; a config key is set with --set: --set {close[0]}={value}"
    example = "(e.g. --set evaluations=20000)"
    return f"{message}; config keys are set with --set KEY=VALUE {example}"


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the CLI; returns the exit code (2 for bad input)."""
    parser = _build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, unknown = parser.parse_known_args(_hide_plugin_arguments(argv, parser))
    if unknown:
        parser.error(_unrecognized(args.command, unknown))
    try:
        if args.command not in _HANDLERS:  # a command from the lfbd.commands group
            at = argv.index(args.command)
            return int(plugins.load("commands", args.command)(argv[at + 1 :]) or 0)
        return _HANDLERS[args.command](args)
    except Exception as error:
        if args.debug or not _is_bad_input(error):
            raise
        print(f"lfbd: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as interrupt:
        print(f"lfbd: {interrupt or 'interrupted'}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
