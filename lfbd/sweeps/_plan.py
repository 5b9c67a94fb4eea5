"""A sweep file and the runs it plans: every (cell, seed) of a grid of config
overrides, resolved into a config and executed into its own run folder.

`lfbd.sweeps._ablation` runs a sweep and tabulates it; where the runs execute
(one after another, in a process pool, on a Ray cluster) is a
`lfbd.sweeps._executors` strategy. The sweep file's keys are described in
`lfbd.sweeps._ablation`.
"""

from __future__ import annotations

import hashlib
import itertools
import re
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from lfbd.config import _catalog as catalog
from lfbd.config._loading import load_config
from lfbd.config._overrides import OverrideError, apply_overrides, as_overrides
from lfbd.config._schema import MAX_NAME_BYTES, ExperimentConfig, check_folder_name
from lfbd.config._tree import (
    ConfigError,
    anchor_override,
    config_path,
    load_config_tree,
    missing_plugins,
    read_yaml_mapping,
)
from lfbd.registry import _plugins as plugins
from lfbd.store._checkpoints import list_checkpoints, signed_by_you
from lfbd.store._layout import RunLayout
from lfbd.store._run_files import is_finished, read_summary

_METRIC_PART = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*")

DEFAULT_METRICS = ["total_solutions", "valid_solutions", "wall_time_s", "cpu_time_s"]


class Sweep(BaseModel):
    """A validated sweep file (see the module docstring)."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1)
    base: str | None = None
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    cells: list[dict[str, Any]] = Field(default_factory=list)
    seeds: list[int] = Field(default_factory=lambda: [0, 1, 2], min_length=1)
    set: dict[str, Any] = Field(default_factory=dict)
    metrics: list[str] = Field(default_factory=lambda: list(DEFAULT_METRICS))
    resources_per_run: dict[str, float] = Field(default_factory=lambda: {"CPU": 1.0})
    max_retries: int = Field(default=3, ge=0)
    #: experiment or plugin name -> the package that ships it (named when skipped)
    requires: dict[str, str] = Field(default_factory=dict)
    folder: Path = Field(default=Path("."), exclude=True)
    source: str = Field(default="sweep", exclude=True)

    @field_validator("name")
    @classmethod
    def _name_is_a_folder_name(cls, name: str) -> str:
        check_folder_name(name, "sweep name")
        return name

    @field_validator("metrics")
    @classmethod
    def _metrics_are_summary_keys(cls, metrics: list[str]) -> list[str]:
        """A metric is a dotted ``summary.json`` key (``constraints.franka.valid``),
        and also the name of its figure in the sweep folder: never a path."""
        for metric in metrics:
            parts = metric.split(".")
            if len(metric) > 200 or not all(_METRIC_PART.fullmatch(p) for p in parts):
                raise ValueError(
                    f"metrics entry {metric!r} is not a summary key: dotted names of "
                    "letters, digits, '_' and '-' only (it also names a figure file)"
                )
        return metrics

    def cell_overrides(self) -> list[dict[str, Any]]:
        """Every cell as a dict of dotted-key overrides (grid product, then cells)."""
        keys = list(self.grid)
        product = (
            [
                dict(zip(keys, values, strict=True))
                for values in itertools.product(*(self.grid[k] for k in keys))
            ]
            if keys
            else []
        )
        cells = product + [dict(c) for c in self.cells]
        return cells or [{}]


@dataclass(frozen=True)
class PlannedRun:
    """One (cell, seed) of a sweep.

    Attributes:
        cell: The cell's overrides (``experiment`` included when it has one).
        label: A folder-safe name of the cell.
        seed: The run seed.
        path: The run folder.
    """

    cell: dict[str, Any]
    label: str
    seed: int
    path: Path

    @property
    def finished(self) -> bool:
        """Whether the run folder holds a finished run (asked of the run folder)."""
        return is_finished(self.path)


def sweep_names() -> dict[str, Path]:
    """The file of every sweep lfbd knows by name ([`lfbd.config`][lfbd.config]:
    ``./experiments/ablations``, then lfbd's and each plugin's)."""
    return {name: entry.path for name, entry in catalog.sweeps().items()}


def load_sweep(source: str | Path) -> Sweep:
    """Reads and validates a sweep file (a path or a shipped sweep's short name).

    Raises:
        ConfigError: One sentence naming the file and the key at fault.
    """
    path = Path(source)
    if not path.is_file():
        names = sweep_names()
        if str(source) not in names:
            raise ConfigError(
                f"{str(source)!r} is neither a sweep file nor a shipped sweep; "
                "shipped: "
                f"{', '.join(sorted(names)) or 'none'}."
            )
        path = names[str(source)]
    raw = read_yaml_mapping(path, "Sweep file")
    try:
        sweep = Sweep.model_validate(
            {**raw, "folder": path.parent, "source": str(path)}
        )
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise ConfigError(f"{path}: sweep key {where!r}: {first['msg']}.") from error
    for cell in sweep.cell_overrides():
        if "experiment" not in cell and sweep.base is None:
            raise ConfigError(
                f"{path}: cell {cell} names no `experiment` and the sweep has no "
                "`base`."
            )
    return sweep


def _slug(cell: dict[str, Any]) -> str:
    """A folder-safe cell name: its ``label``, else ``experiment,key=value,...``."""
    if "label" in cell:
        text = str(cell["label"])
    else:
        text = ",".join(
            str(value) if key == "experiment" else f"{key.split('.')[-1]}={value}"
            for key, value in cell.items()
        )
    # One folder name: no separators, and no leading dot (so never "." or "..").
    slug = re.sub(r"[^A-Za-z0-9_.=+-]+", "_", text).strip("_,").lstrip(".")
    if len(slug) > MAX_NAME_BYTES:  # ASCII: a folder name holds 255 bytes
        digest = hashlib.sha256(text.encode()).hexdigest()[:12]
        slug = f"{slug[: MAX_NAME_BYTES - 13]}-{digest}"
    return slug or "base"


def plan(
    sweep: Sweep, out: str | Path | None = None, seeds: Sequence[int] | None = None
) -> list[PlannedRun]:
    """Every (cell, seed) of ``sweep``, cells in file order, seeds innermost."""
    root = Path(out) if out is not None else Path("ablations") / sweep.name
    runs = []
    for cell in sweep.cell_overrides():
        label = _slug(cell)
        for seed in seeds if seeds is not None else sweep.seeds:
            runs.append(
                PlannedRun(
                    cell, label, int(seed), root / "runs" / label / f"seed{seed}"
                )
            )
    return runs


def _base_of(sweep: Sweep, cell: dict[str, Any]) -> str:
    base = str(cell.get("experiment", sweep.base))
    candidate = sweep.folder / base
    return str(candidate) if candidate.suffix in {".yaml", ".yml"} else base


def resolve(
    sweep: Sweep,
    planned: PlannedRun,
    overrides: Sequence[str] = (),
    allow_import_targets: bool = False,
) -> ExperimentConfig | dict[str, Any]:
    """The resolved config of one (cell, seed), or its results row when it cannot
    run: ``skipped`` (a plugin, or the experiment a plugin ships, is not installed)
    or ``failed`` (a bad config)."""
    cell = {k: v for k, v in planned.cell.items() if k not in ("experiment", "label")}
    where = f"{sweep.source} cell {planned.label!r}:"
    try:
        # A sweep file's relative paths resolve from its folder, as a config's do.
        from_file = [
            *as_overrides(cell, where),
            *as_overrides(sweep.set, f"{sweep.source} set:"),
        ]
        all_overrides = [
            *(
                replace(anchor_override(o, sweep.folder), from_file=True)
                for o in from_file
            ),
            *as_overrides(list(overrides), "--set"),
        ]
        return load_config(
            _base_of(sweep, planned.cell),
            all_overrides,
            seed=planned.seed,
            allow_import_targets=allow_import_targets,
        )
    except (ConfigError, OverrideError) as error:
        missing = isinstance(
            error.__cause__,
            plugins.PluginNotFoundError | catalog.ExperimentNotFoundError,
        )
        package = _package_needed(sweep, planned.cell) if missing else None
        return {
            **first_columns(planned),
            "status": "skipped" if missing else "failed",
            "error": str(error) if package is None else package,
        }


def _package_needed(sweep: Sweep, cell: dict[str, Any]) -> str | None:
    """The sentence naming the package a skipped cell needs, from the sweep's
    ``requires`` (``None`` when it names none of the cell's values)."""
    for value in cell.values():
        if isinstance(value, str) and value in sweep.requires:
            package = sweep.requires[value]
            where = (  # lfbd's own plugins install from its repository
                f" (from a clone of lfbd: pip install -e plugins/{package})"
                if package.startswith("lfbd-")
                else ""
            )
            return (
                f"{value!r} ships with the plugin package {package}, which is not "
                f"installed: pip install {package}{where}"
            )
    return None


def plugins_not_installed(sweep: Sweep) -> list[str]:
    """The plugins some cell of ``sweep`` names that are not installed, as
    [`missing_plugins()`][lfbd.config.missing_plugins] words them, and the
    experiments no installed package ships (``"experiment 'x'"``); the
    configs are read, no plugin is loaded. A cell whose config is malformed is left
    to [`resolve()`][lfbd.sweeps.resolve] to report."""
    missing: list[str] = []
    for cell in sweep.cell_overrides():
        keys = {k: v for k, v in cell.items() if k not in ("experiment", "label")}
        try:
            tree = load_config_tree(config_path(_base_of(sweep, cell)))
            apply_overrides(
                tree, [*as_overrides(keys, "cell"), *as_overrides(sweep.set, "set")]
            )
        except (ConfigError, OverrideError) as error:
            if isinstance(error.__cause__, catalog.ExperimentNotFoundError):
                missing.append(f"experiment {str(error.__cause__)!r}")
            continue
        missing += missing_plugins(tree)
    return list(dict.fromkeys(missing))


def first_columns(planned: PlannedRun) -> dict[str, Any]:
    """The columns of a results row that name its run: cell, the cell's keys, seed."""
    return {"cell": planned.label, **planned.cell, "seed": planned.seed}


def execute(
    config: ExperimentConfig,
    planned: PlannedRun,
    path: Path,
    *,
    allow_import_targets: bool = False,
    trust_checkpoint: bool = False,
    callbacks: Sequence[Any] = (),
) -> dict[str, Any]:
    """Runs one resolved (cell, seed) into ``path``; returns its results row (never
    raises: a failing run is recorded with its error).

    A folder holding a checkpoint of this config (signed by you, or from a source
    the caller trusts) is resumed from it; any other earlier attempt in the folder
    is lfbd's own and is started afresh.
    """
    from lfbd._runner import resume, run

    row = first_columns(planned)
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    try:
        newest = list_checkpoints(RunLayout(path).checkpoints)
        if newest and (
            trust_checkpoint or signed_by_you(newest[0], identity=config.identity)
        ):
            result = resume(
                path,
                progress=False,
                trust_checkpoint=trust_checkpoint,
                allow_import_targets=allow_import_targets,
                callbacks=callbacks,
            )
        else:
            result = run(
                config,
                out=path,
                progress=False,
                overwrite=True,
                allow_import_targets=allow_import_targets,
                callbacks=callbacks,
            )
    except Exception as error:  # a failing run is recorded; the sweep goes on
        last = traceback.format_exception_only(type(error), error)[-1].strip()
        return {**row, "status": "failed", "error": last}
    return {
        **row,
        **_flatten(result.summary),
        "status": "done",
        "error": "",
        "sweep_wall_s": time.perf_counter() - start_wall,
        "sweep_cpu_s": time.process_time() - start_cpu,
    }


def resolve_and_execute(
    sweep: Sweep,
    planned: PlannedRun,
    overrides: list[str],
    allow_import_targets: bool = False,
    callbacks: Sequence[Any] = (),
) -> dict[str, Any]:
    """Resolves and runs one (cell, seed) in this process; returns its row (what the
    serial and process-pool executors run). ``callbacks`` are added to the run."""
    config = resolve(sweep, planned, overrides, allow_import_targets)
    if isinstance(config, dict):
        return config
    return execute(
        config,
        planned,
        planned.path,
        allow_import_targets=allow_import_targets,
        callbacks=callbacks,
    )


def _flatten(summary: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Scalar figures of a summary; nested ones as ``analysis.coverage.x`` keys."""
    flat: dict[str, Any] = {}
    for key, value in summary.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        elif isinstance(value, int | float | str) or value is None:
            flat[f"{prefix}{key}"] = value
    return flat


def finished_row(planned: PlannedRun) -> dict[str, Any]:
    """The results row of a run that finished earlier, read from its summary."""
    return {
        **first_columns(planned),
        **_flatten(read_summary(planned.path) or {}),
        "status": "done",
        "error": "",
    }


def log_row(
    log: Callable[[str], None], i: int, total: int, row: dict[str, Any]
) -> None:
    """Logs one finished (cell, seed): ``[i/total] cell seed k: status``."""
    status = row["status"]
    detail = f": {row['error']}" if row.get("error") else ""
    log(f"[{i + 1}/{total}] {row['cell']} seed {row['seed']}: {status}{detail}")


@dataclass(frozen=True)
class SweepJob:
    """The unfinished runs of a sweep, handed to an executor.

    Attributes:
        sweep: The sweep the runs belong to.
        runs: The unfinished runs and their positions in the sweep.
        overrides: ``key=value`` overrides applied to every run.
        allow_import_targets: As for [`resolve()`][lfbd.sweeps.resolve].
        total: The sweep's number of runs (for the log).
        log: Called with one line per run.
    """

    sweep: Sweep
    runs: Sequence[tuple[int, PlannedRun]]
    overrides: Sequence[str] = ()
    allow_import_targets: bool = False
    total: int = 0
    log: Callable[[str], None] = print

    def resolve_and_execute(self, planned: PlannedRun) -> dict[str, Any]:
        """Resolves and runs one of the runs in this process; returns its row."""
        return resolve_and_execute(
            self.sweep, planned, list(self.overrides), self.allow_import_targets
        )
