"""What each ``lfbd`` command does, once [`lfbd.cli`][lfbd.cli] has parsed it:
one ``_cmd_<command>(args) -> exit code`` function per command, in `HANDLERS`.

Each handler imports the modules it needs when it runs, so that ``lfbd --help`` and
``lfbd plugins`` stay fast.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from lfbd.registry import _plugins as plugins
from lfbd.store._layout import RunLayout

#: ``lfbd ablate``, ``lfbd reproduce``: some runs failed, cells were skipped or
#: findings do not hold.
EXIT_RUNS_FAILED = 1


def _compact(value):
    """A summary without its per-demonstration lists (they stay in summary.json)."""
    if isinstance(value, dict):
        return {
            k: _compact(v) for k, v in value.items() if not k.startswith("per_demo")
        }
    return value


def _cmd_run(args: argparse.Namespace) -> int:
    from lfbd._runner import resume, run
    from lfbd.config._overrides import Override, as_overrides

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
            ray_address=args.ray_address,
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
    for label, check in summary.get("constraints", {}).items():
        if "disagreement_bound_95" in check:  # a sampled re-check
            print(
                f"  re-check:  {label}: {check['disagreements']:,} disagreements in "
                f"{check['elites']:,} elites re-simulated (every valid one); at most "
                f"{100 * check['disagreement_bound_95']:.2g} % of the "
                f"{check['unchecked']:,} unchecked would disagree (95 % bound)"
            )
    plots = sorted(p.name for p in Path(path).glob("*.png"))
    if plots:
        print(f"  look at:   {', '.join(plots)}")
    print("  figures:   summary.json (lfbd run --json prints it)")
    print(f"  search:    lfbd search {path} --likelihood most --n 10")
    demos = RunLayout(path).demos
    if demos.is_file():  # its own demonstrations: a query that exists
        print(
            f"             lfbd search {path} --match-demo {demos} "
            "--demo demo_0000 --n 5"
        )
    print(f"  analyse:   lfbd analyse {path}")


def _cmd_render(args: argparse.Namespace) -> int:
    from lfbd._run import load_run
    from lfbd.views._animation import render_elite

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
    from lfbd._run import load_run
    from lfbd.store._run_files import write_search_results
    from lfbd.utils import _safe_yaml as safe_yaml
    from lfbd.views import search
    from lfbd.views._plots import LIKELIHOOD_CMAP, plot_search

    if args.n is not None and args.n < 1:
        raise ValueError(f"--n must be at least 1, got {args.n}.")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}.")
    if args.demo is not None and args.match_demo is None:
        raise ValueError(
            f"--demo {args.demo} picks the query of --match-demo; give --match-demo "
            "FILE too."
        )
    run = load_run(args.run_dir, allow_import_targets=args.allow_import_targets)
    out = Path(args.out) if args.out else RunLayout(args.run_dir).search
    query_states = None
    if args.constraint is not None:
        from lfbd._steps import ConstraintsStep

        spec = search.constraint_spec(
            safe_yaml.load(args.constraint, "--constraint"),
            allow_import_targets=args.allow_import_targets,
        )
        stem = _slug(args.name) if args.name else f"constraint-{_slug(args.constraint)}"
        query = search.ConstraintQuery(
            spec, args.constraint, stem, n=args.n, side_by_side=False
        )
        step = ConstraintsStep(
            queries=[query],
            evaluator=("ray", {"workers": args.workers})
            if args.workers
            else ("local", {}),
            plots=True,
            folder=out,
            progress=True,
        )
        written = step.apply(run)
        _print_found(step.found[args.constraint], written[0].with_suffix(""))
        return 0
    if args.match_demo is not None:
        from lfbd.store._trajectory_files import load_trajectory

        query_states = load_trajectory(
            args.match_demo, run.environment.state_dim, key=args.demo
        )
        frame = search.closest_to_demo(
            run,
            query_states,
            n=args.n or 5,
            distance=args.distance,
            valid_only=args.valid_only,
        )
        query_name = Path(args.match_demo).stem + (f"-{args.demo}" if args.demo else "")
        stem = f"match-demo-{_slug(query_name)}"
        ranking = {
            "encoder": f"the {run.config.encoder.name} encoder's code distance",
            "hamming": "the share of code positions that differ",
            "euclidean": "the euclidean distance of the codes",
        }[args.distance]
        title = (
            f"{len(frame)} elites closest to {Path(args.match_demo).name}"
            f"{f' [{args.demo}]' if args.demo else ''}\n"
            f"ranked by {ranking}; the query dashed"
        )
        values, label = frame["distance"].to_numpy(), f"{args.distance} distance"
        cmap = "plasma_r"  # closest brightest
    else:
        frame = search.by_likelihood(
            run,
            n=args.n or 10,
            most=args.likelihood == "most",
            valid_only=args.valid_only,
        )
        label = run.encoder.score_label
        stem, title = (
            f"likelihood-{args.likelihood}",
            f"the {len(frame)} {args.likelihood} likely "
            f"{'valid ' if args.valid_only else ''}elites, ranked by {label}",
        )
        values = frame["log_likelihood"].to_numpy()
        cmap = LIKELIHOOD_CMAP
    stem = write_search_results(out, _slug(args.name) if args.name else stem, frame)
    plot_search(
        run.environment,
        search.trajectories(run, frame, run.environment) if len(frame) else [],
        out / f"{stem}.png",
        values=values,
        value_label=label,
        cmap=cmap,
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
    from lfbd._run import analyse

    result = analyse(args.run_dir, allow_import_targets=args.allow_import_targets)
    print(json.dumps(_compact(result), indent=2))
    print(f"Wrote {RunLayout(args.run_dir).analysis}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from lfbd._run import load_run
    from lfbd.store._run_folder import RunFolder

    run = load_run(args.run_dir, allow_import_targets=args.allow_import_targets)
    with RunFolder.open(args.run_dir) as folder:
        written = run.export(args.format, args.out, valid_only=args.valid_only)
    if args.format == "minari":
        where = Path(args.out) if args.out else folder.layout.export_minari
        print(
            f"Wrote Minari dataset {written!r} under {where}; load it with "
            f"MINARI_DATASETS_PATH={where} and minari.load_dataset({written!r})"
        )
    else:
        print(f"Wrote {written}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from lfbd._run import plot

    for path in plot(
        args.run_dir,
        kind=args.kind,
        colour=args.colour,
        dims=tuple(args.dims),
        allow_import_targets=args.allow_import_targets,
    ):
        print(f"Wrote {path}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from lfbd._run import load_run
    from lfbd.views._report import write_report

    run = load_run(args.run_dir, allow_import_targets=args.allow_import_targets)
    print(f"Wrote {write_report(run, args.out)}")
    return 0


def _cmd_ablate(args: argparse.Namespace) -> int:
    from lfbd.sweeps._ablation import load_sweep, plan, run_sweep, sweep_folder
    from lfbd.sweeps._plan import resolve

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
    root = sweep_folder(sweep, args.out)
    print(
        ", ".join(f"{n} {s}" for s, n in counts.items())
        + f"; the table is {root / 'table.md'}, one row per run in "
        f"{root / 'results.csv'}, a figure per metric beside them"
    )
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
    from lfbd.store._legacy import convert_pickled_run

    if not args.trust_pickle:
        raise ValueError(
            "lfbd convert-run unpickles the folder's encoder.pkl, which runs any code "
            "it holds; pass --trust-pickle to confirm you made this folder yourself."
        )
    folder = convert_pickled_run(args.run_dir)
    print(f"Converted {folder}: encoder.pkl -> encoder.json + encoder.npz")
    return 0


def _cmd_plugins(args: argparse.Namespace) -> int:
    if args.action == "check":
        return _check_plugin(
            args.name, args.group, args.params, args.allow_import_targets
        )
    if args.name is not None or args.group is not None or args.params:
        raise ValueError(
            "lfbd plugins takes a name, --group or --set only after 'check'."
        )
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


def _check_plugin(
    name: str | None,
    group: str | None,
    settings: list[str],
    allow_import_targets: bool = False,
) -> int:
    """``lfbd plugins check NAME``: one line per conformance check; exit 1 when one
    fails (or the plugin cannot be built with the given parameters). ``NAME`` is a
    registered plugin name; a ``package.module:Attr`` import target only with
    ``allow_import_targets`` (importing it runs its code), as in a config."""
    from lfbd.config._overrides import parse_override
    from lfbd.testing import CHECKED_GROUPS, ConformanceError, plugin_checks

    params = {}
    for text in settings:
        override = parse_override(text, f"--set {text}")
        if override.delete or "." in override.key:
            raise ValueError(f"--set {text}: give one parameter as KEY=VALUE.")
        params[override.key] = override.value

    if not name:
        raise ValueError("lfbd plugins check needs a plugin name, e.g. gmm-topm.")
    registered = any(name in plugins.available(g) for g in CHECKED_GROUPS)
    if ":" in name and not registered and not allow_import_targets:
        raise ValueError(
            f"{name!r} is an import target, not a registered plugin name: lfbd "
            "plugins check imports only registered plugins (see `lfbd plugins`). For "
            "code you trust, pass --allow-import-targets."
        )
    groups = (
        [group]
        if group
        else [g for g in CHECKED_GROUPS if name in plugins.available(g)]
    )
    if not groups:
        raise ValueError(
            f"no plugin named {name!r} is installed in a group that has checks "
            f"({', '.join(CHECKED_GROUPS)}); lfbd plugins lists them."
        )
    failed = 0
    for kind in groups:
        try:
            checks = plugin_checks(kind, name, params)
        except (TypeError, ValueError) as error:
            failed += 1
            given = params or "no parameters"
            why = f"{type(error).__name__}: {error}"
            print(f"FAIL  {kind[:-1]} {name}  cannot be built with {given}: {why}")
            continue
        for check in checks:
            try:
                check()
            except ConformanceError as error:
                failed += 1
                reason = str(error).removeprefix(f"{check.plugin} [{check.name}]: ")
                print(f"FAIL  {kind[:-1]} {name}  {check.name}: {reason}")
            else:
                print(f"ok    {kind[:-1]} {name}  {check.name}")
    checked = " and ".join(groups)
    print(
        f"{failed} of the checks failed ({checked})." if failed else "All checks pass."
    )
    return EXIT_RUNS_FAILED if failed else 0


def _cmd_experiments(_: argparse.Namespace) -> int:
    from lfbd.config import _catalog as catalog
    from lfbd.config._schema import load_config_tree
    from lfbd.config._tree import missing_plugins
    from lfbd.sweeps._ablation import load_sweep
    from lfbd.sweeps._plan import plugins_not_installed

    listings = (
        (
            "experiments (lfbd run NAME)",
            catalog.experiments(),
            "config",
            lambda path: missing_plugins(load_config_tree(path)),
        ),
        (
            "sweeps (lfbd ablate NAME)",
            catalog.sweeps(),
            "sweep",
            lambda path: plugins_not_installed(load_sweep(path)),
        ),
    )
    for title, entries, what, needs in listings:
        print(f"{title}:")
        for name, entry in entries.items():
            try:
                missing = needs(entry.path)
            except ValueError as error:  # ConfigError included
                missing = [f"a valid {what}: {error}"]
            mark = f"  [needs {'; '.join(missing)}]" if missing else ""
            source = entry.source.distribution or entry.source.name
            print(f"  {name:<32} {source:<14} {entry.path}{mark}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from lfbd.paper._reproduce import reproduce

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
HANDLERS = {
    "run": _cmd_run,
    "render": _cmd_render,
    "search": _cmd_search,
    "analyse": _cmd_analyse,
    "plot": _cmd_plot,
    "export": _cmd_export,
    "report": _cmd_report,
    "convert-run": _cmd_convert_run,
    "ablate": _cmd_ablate,
    "reproduce": _cmd_reproduce,
    "plugins": _cmd_plugins,
    "experiments": _cmd_experiments,
}
