"""The ``lfbd`` command line's parser: one ``_add_<command>`` function per command.

[`lfbd.cli`][lfbd.cli] parses with it and hands the arguments to the command's
handler in `lfbd.cli._commands`; a plugin's command (entry-point group
``lfbd.commands``) gets a subparser here and parses its own arguments.
"""

from __future__ import annotations

import argparse
from typing import Any

from lfbd.registry import _plugins as plugins


def _version() -> str:
    from lfbd import __version__

    return f"lfbd {__version__}"


def build_parser() -> argparse.ArgumentParser:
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
    listing = commands.add_parser(
        "plugins",
        help="list every plugin name and its distribution; 'check NAME' runs its "
        "conformance checks",
    )
    listing.add_argument(
        "action", nargs="?", choices=["check"], help="check: run a plugin's checks"
    )
    listing.add_argument("name", nargs="?", help="the plugin to check")
    listing.add_argument(
        "--group",
        default=None,
        help="its entry-point group (default: every group that has the name)",
    )
    listing.add_argument(
        "--set",
        dest="params",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a parameter of the plugin, as in its config section (YAML value; "
        "repeatable), e.g. --set id=CartPole-v1",
    )
    listing.add_argument(
        "--allow-import-targets",
        action="store_true",
        help="let check name a 'package.module:Attr' import target besides "
        "registered plugins (only for code you trust: importing runs it)",
    )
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
        help="join the Ray cluster at ADDR ('auto', 'host:port' or 'ray://host:port'; "
        "with --resume, the cluster the run ran on: a file never chooses one) "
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
    search.add_argument(
        "--demo",
        metavar="NAME",
        default=None,
        help="with --match-demo: the array to read of an .npz holding several (a "
        "run's own demos.npz holds demo_0000, demo_0001, ...)",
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
    plot.add_argument(
        "run_dir",
        help="a run folder written by `lfbd run` (--kind growth: or a sweep folder)",
    )
    plot.add_argument(
        "--kind",
        choices=["run", "archive", "growth"],
        default="run",
        help="run: trajectories and growth (default); archive: the archive itself "
        "(archive.png); growth: elites, valid elites, QD score of every run of a sweep",
    )
    plot.add_argument(
        "--colour",
        choices=["objective", "valid", "log_likelihood", "mode"],
        default=None,
        help="--kind archive: what colours the elites of every panel (mode: the way "
        "each solves the task, where the environment labels modes); default: the "
        "heatmap by objective, the code-distance panel by mode where the "
        "environment labels modes, else by objective",
    )
    plot.add_argument(
        "--dims",
        type=int,
        nargs=2,
        default=[0, 1],
        metavar=("I", "J"),
        help="--kind archive: the measure dimensions of a grid/CVT heatmap",
    )

    report = commands.add_parser(
        "report",
        help="write a run as one self-contained, interactive HTML page",
        parents=[trusting],
    )
    report.add_argument("run_dir", help="a run folder written by `lfbd run`")
    report.add_argument(
        "--out", default=None, help="the HTML file (default RUN/report.html)"
    )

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
