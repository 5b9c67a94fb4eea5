"""The LfBD run loop (Alg. 2) and its outputs.

One run: build the environment from its spec, fit the encoder on the environment's
demonstrations, evaluate ``initial_samples`` uniformly drawn policies, then ask the
emitters (through a ribs :class:`~ribs.schedulers.Scheduler`) for batches of mutated
elites until the evaluation budget is spent. Every batch is rolled out, encoded and
told to the archive with the extra fields ``valid`` and ``log_likelihood``.

A run folder (see :mod:`lfbd.run_folder` for its layout, lock and atomic writes) holds
``config.yaml`` (fully resolved), ``demos.npz``, ``archive.npz``, ``encoder.pkl``,
``metrics.csv`` (one row per iteration), ``summary.json`` and PNG plots;
:func:`load_run` reads it back. The search's outputs are written before the post-run
steps (analysis, plots), which ``summary.json`` lists in ``pending`` until they are
done, so an interruption there never loses the search.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from ribs.archives import ArchiveBase
from ribs.schedulers import Scheduler
from tqdm.auto import tqdm

from lfbd import plugins
from lfbd.checkpoints import (
    CheckpointError,
    latest_checkpoint,
    list_checkpoints,
    write_checkpoint,
)
from lfbd.config import CheckpointSection, ConfigError, ExperimentConfig, load_config
from lfbd.encoders import Encoder
from lfbd.envs import Environment, EnvironmentSpec
from lfbd.evaluators import Evaluator
from lfbd.overrides import Override
from lfbd.run_folder import (
    EXTRA_FIELDS,
    Run,
    RunFolder,
    RunFolderError,
    convert_pickled_run,
    is_complete,
    load_run,
    write_config,
    write_demos,
    write_search_outputs,
    write_summary,
)
from lfbd.seeding import component_seeds, rollout_seeds
from lfbd.trajectories import TrajectoryBatch
from lfbd.trajectory_files import load_demos

__all__ = [
    "EXTRA_FIELDS",
    "Run",
    "RunInterrupted",
    "check_batch_memory",
    "convert_pickled_run",
    "load_run",
    "resume",
    "run",
    "write_summary",
]

_METRIC_COLUMNS = [
    "iteration",
    "phase",
    "evaluations",
    "archive_size",
    "valid_elites",
    "qd_score",
    "best_reward",
    "wall_time_s",
]


def _split(total: int, parts: int) -> list[int]:
    base, extra = divmod(total, parts)
    return [base + (1 if i < extra else 0) for i in range(parts)]


class _Loop:
    """The mutable state of one run; :func:`run` drives it."""

    def __init__(
        self,
        config: ExperimentConfig,
        environment: Environment,
        demos: TrajectoryBatch,
        encoder: Encoder,
        start_wall: float,
        start_cpu: float,
    ) -> None:
        self.start_wall = start_wall
        self.start_cpu = start_cpu
        self.config = config
        spec = EnvironmentSpec(config.environment.name, config.environment.kwargs)
        self.environment = environment
        self.demos = demos
        self.encoder = encoder
        self.measure_space = self.encoder.measure_space

        n_emitters = len(config.emitters)
        sample_seed, archive_seed, *emitter_seeds = component_seeds(
            config.seed, 2 + n_emitters
        )
        self.rng = np.random.default_rng(sample_seed)
        archive_factory = plugins.load("archives", config.archive.name)
        self.archive: ArchiveBase = archive_factory(
            solution_dim=self.environment.param_dim,
            measure_space=self.measure_space,
            extra_fields=EXTRA_FIELDS,
            qd_score_offset=self.environment.qd_score_offset,
            seed=archive_seed,
            **config.archive.kwargs,
        )
        bounds = np.asarray(self.environment.param_bounds, dtype=np.float64)
        self.bounds = bounds
        emitters = []
        for section, size, emitter_seed in zip(
            config.emitters,
            _split(config.batch_size, n_emitters),
            emitter_seeds,
            strict=True,
        ):
            factory = plugins.load("emitters", section.name)
            emitters.append(
                factory(
                    self.archive,
                    bounds=bounds,
                    batch_size=size,
                    seed=emitter_seed,
                    **section.kwargs,
                )
            )
        self.scheduler = Scheduler(self.archive, emitters)
        evaluator_factory = plugins.load("evaluators", config.evaluator.name)
        self.evaluator: Evaluator = evaluator_factory(spec, **config.evaluator.kwargs)
        self.rollout_time = 0.0
        self.evaluations = 0
        self.initial_remaining = config.initial_samples
        self.rows: list[dict[str, Any]] = []
        # Wall / CPU time of earlier sessions of a resumed run.
        self.wall_before = self.cpu_before = 0.0

    @property
    def done(self) -> bool:
        """Whether the budget is spent."""
        return (
            self.initial_remaining == 0 and self.evaluations >= self.config.evaluations
        )

    def step(self) -> None:
        """One batch: uniform initial samples first, then emitter rounds."""
        if self.initial_remaining > 0:
            n = min(self.initial_remaining, self.config.batch_size)
            self.initial_step(n)
            self.initial_remaining -= n
        else:
            self.mutation_step()

    def wall_time(self) -> float:
        return self.wall_before + time.perf_counter() - self.start_wall

    def cpu_time(self) -> float:
        return (
            self.cpu_before
            + time.process_time()
            - self.start_cpu
            + self.evaluator.worker_cpu_time_s
        )

    def state(self) -> dict[str, Any]:
        """Everything a resumed run needs to continue exactly (picklable)."""
        return {
            "format_version": 1,
            "config": self.config.to_dict(),
            "archive_and_scheduler": (self.archive, self.scheduler),
            "encoder": self.encoder,
            "rng": self.rng,
            "evaluations": self.evaluations,
            "initial_remaining": self.initial_remaining,
            "rows": self.rows,
            "rollout_time": self.rollout_time,
            "wall_time_s": self.wall_time(),
            "cpu_time_s": self.cpu_time(),
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Continues from :meth:`state` (of a run with the same config)."""
        self.archive, self.scheduler = state["archive_and_scheduler"]
        self.encoder = state["encoder"]
        self.measure_space = self.encoder.measure_space
        self.rng = state["rng"]
        self.evaluations = state["evaluations"]
        self.initial_remaining = state["initial_remaining"]
        self.rows = list(state["rows"])
        self.rollout_time = state["rollout_time"]
        self.start_wall = time.perf_counter()
        self.start_cpu = time.process_time()
        self.wall_before = state["wall_time_s"]
        self.cpu_before = state["cpu_time_s"]

    def _evaluate(self, params: np.ndarray) -> dict[str, np.ndarray]:
        seeds = rollout_seeds(self.config.seed, self.evaluations, len(params))
        start = time.perf_counter()
        rollouts = self.evaluator.evaluate(params, seeds)
        self.rollout_time += time.perf_counter() - start
        codes, log_likelihood = self.encoder.encode_and_score(rollouts.states)
        self.evaluations += len(params)
        return {
            "objective": rollouts.reward,
            "measures": codes,
            "valid": rollouts.valid,
            "log_likelihood": log_likelihood,
        }

    def initial_step(self, n: int) -> None:
        """Evaluates ``n`` policies drawn uniformly within the parameter bounds."""
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        params = self.rng.uniform(low, high, size=(n, len(low)))
        self.archive.add(params, **self._evaluate(params))
        self._record("initial")

    def mutation_step(self) -> None:
        """One ask / evaluate / tell round of the emitters."""
        params = self.scheduler.ask()
        self.scheduler.tell(**self._evaluate(params))
        self._record("mutation")

    def _record(self, phase: str) -> None:
        stats = self.archive.stats
        self.rows.append(
            {
                "iteration": len(self.rows),
                "phase": phase,
                "evaluations": self.evaluations,
                "archive_size": len(self.archive),
                "valid_elites": int(np.count_nonzero(self.archive.data("valid"))),
                "qd_score": float(stats.qd_score),
                "best_reward": float("nan")
                if stats.obj_max is None
                else float(stats.obj_max),
                "wall_time_s": self.wall_time(),
            }
        )

    def summary(self) -> dict[str, Any]:
        last = self.rows[-1] if self.rows else {}
        stats = self.archive.stats
        return {
            "name": self.config.name,
            "seed": self.config.seed,
            "evaluations": self.evaluations,
            "total_solutions": len(self.archive),
            "valid_solutions": int(last.get("valid_elites", 0)),
            "qd_score": float(stats.qd_score),
            "coverage": float(stats.coverage),
            "best_reward": last.get("best_reward", float("nan")),
            "n_components": int(getattr(self.encoder, "n_components_", 0)) or None,
            "code_dim": self.measure_space.dim,
            "completed": self.done,
            "wall_time_s": self.wall_time(),
            "cpu_time_s": self.cpu_time(),
            "evaluator": self.config.evaluator.name,
            "workers": int(self.evaluator.workers),
            "rollouts_per_s": self.evaluations / max(self.rollout_time, 1e-12),
        }


def run(
    config: str | Path | Mapping[str, Any] | ExperimentConfig,
    overrides: Mapping[str, Any] | Sequence[str | Override] | None = None,
    out: str | Path | None = None,
    seed: int | None = None,
    *,
    progress: bool = True,
    save: bool = True,
    overwrite: bool = False,
    allow_import_targets: bool = False,
) -> Run:
    """Runs one LfBD experiment.

    Args:
        config: A YAML path, a short name (``"planning-multimodal"``), a dict or an
            :class:`~lfbd.config.ExperimentConfig`.
        overrides: Dotted-key overrides, ``["encoder.m=4", "~encoder.m"]`` or
            ``{"encoder.m": 4}`` (see :mod:`lfbd.overrides`).
        out: Run folder; default ``runs/<name>``.
        seed: Replaces the config's seed.
        progress: Show a tqdm progress bar.
        save: Write the run folder (config, archive, encoder, metrics, summary,
            plots).
        overwrite: Empty ``out`` first when it holds an earlier lfbd run; without
            it a folder that holds files is refused.
        allow_import_targets: Let the config name ``"module:attr"`` import targets
            besides registered plugins (configs you wrote yourself only).

    Returns:
        The finished :class:`Run`.

    Raises:
        lfbd.config.ConfigError: The config is invalid (nothing has been computed).
        lfbd.run_folder.RunFolderError: ``out`` cannot be used (it holds files, is
            in use by another run, is a file or is not writable).
        RunInterrupted: Ctrl-C; the message says what was saved.
    """
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    if isinstance(config, ExperimentConfig):
        if overrides or seed is not None:
            config = load_config(
                config.to_dict(),
                overrides,
                seed=seed,
                allow_import_targets=allow_import_targets,
            )
    else:
        config = load_config(
            config, overrides, seed=seed, allow_import_targets=allow_import_targets
        )
    path = Path(out) if out is not None else Path("runs") / config.name
    spec = EnvironmentSpec(config.environment.name, config.environment.kwargs)
    environment = spec.make()
    demos = _demos_of(config, environment)
    check_batch_memory(config, environment, demos)
    folder = RunFolder.create(path, overwrite=overwrite) if save else None
    try:
        try:
            encoder_cls = plugins.load("encoders", config.encoder.name)
            encoder = encoder_cls(**config.encoder.kwargs).fit(demos)
            loop = _Loop(config, environment, demos, encoder, start_wall, start_cpu)
        except BaseException as error:
            if folder is not None:  # nothing was computed: leave no trace
                folder.discard()
            if isinstance(error, KeyboardInterrupt):
                raise RunInterrupted(
                    None,
                    "Interrupted before the search started; nothing was computed yet.",
                ) from None
            raise
        if folder is not None:
            write_config(config, folder.path)
            write_demos(demos, folder.path / "demos.npz")
        return _drive(loop, folder, progress)
    finally:
        if folder is not None:
            folder.release()


def resume(
    path: str | Path,
    *,
    progress: bool = True,
    trust_checkpoint: bool = False,
    allow_import_targets: bool = False,
) -> Run:
    """Continues the run in ``path`` from its newest intact checkpoint.

    Only the run folder is used: its ``config.yaml``, its copy of the
    demonstrations and the encoder saved in the checkpoint (no refit), so moving or
    editing the original demonstration file changes nothing. The result is the
    same as that of an uninterrupted run with the same config and seed.

    A checkpoint is a pickle, and is unpickled only when it carries this user's
    signature (see :mod:`lfbd.checkpoints`), unless ``trust_checkpoint``.

    Raises:
        lfbd.checkpoints.CheckpointError: The folder holds no intact checkpoint of
            the config in its ``config.yaml``.
        lfbd.run_folder.RunFolderError: ``path`` is not a run folder or is in use.
    """
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    folder = RunFolder.open(path)
    try:
        config = load_config(
            folder.path / "config.yaml", allow_import_targets=allow_import_targets
        )
        if not list_checkpoints(folder.path / "checkpoints") and is_complete(
            folder.path
        ):
            raise CheckpointError(
                f"The run in {folder.path} is complete; there is nothing to resume."
            )
        state, checkpoint = latest_checkpoint(
            folder.path / "checkpoints",
            identity=config.identity,
            warn=_warn,
            trust=trust_checkpoint,
        )
        spec = EnvironmentSpec(config.environment.name, config.environment.kwargs)
        environment = spec.make()
        demos_path = folder.path / "demos.npz"
        if demos_path.is_file():
            demos = TrajectoryBatch.from_list(load_demos(demos_path))
        elif config.demos is None:  # a folder from before demos.npz was always kept
            demos = environment.demos()
        else:
            raise RunFolderError(
                f"{str(demos_path)!r} is missing: the run's own copy of its "
                "demonstrations is needed to resume it."
            )
        loop = _Loop(
            config, environment, demos, state["encoder"], start_wall, start_cpu
        )
        loop.restore(state)
        _warn(
            f"lfbd: resuming {config.name} from {checkpoint.name} "
            f"({loop.evaluations} evaluations done)."
        )
        return _drive(loop, folder, progress)
    finally:
        folder.release()


def _warn(message: str) -> None:
    print(message, file=sys.stderr)


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C; the message says what was saved and how to go on.

    Attributes:
        path: The run folder, or None when nothing was written.
    """

    def __init__(self, path: Path | None, message: str | None = None) -> None:
        if message is None:
            message = (
                f"Interrupted; resume with: lfbd run --resume {path}"
                if path is not None
                else "Interrupted."
            )
        super().__init__(message)
        self.path = path


@contextlib.contextmanager
def _interrupt_guard():
    """First SIGINT sets the returned flag (the work in flight finishes); a second
    one raises KeyboardInterrupt at once. Only in the main thread."""
    flag = {"stop": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum, frame):
        if flag["stop"]:
            raise KeyboardInterrupt
        flag["stop"] = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def check_batch_memory(
    config: ExperimentConfig, environment: Environment, demos: TrajectoryBatch
) -> None:
    """Refuses a ``batch_size`` whose rollout buffers cannot fit in memory.

    A batch holds, per rollout, its parameters and its states (estimated from the
    longest demonstration), several times over while it is rolled out, encoded and
    added to the archive. More than half the machine's available memory is refused.

    Raises:
        ConfigError: Naming ``batch_size`` and the estimate.
    """
    longest = int(demos.lengths.max()) if len(demos) else 1
    per_rollout = 8 * (4 * longest * environment.state_dim + 4 * environment.param_dim)
    need = config.batch_size * (per_rollout + 256)
    available = _available_memory()
    if available is not None and need > available / 2:
        raise ConfigError(
            f"batch_size = {config.batch_size} needs about {need / 2**30:.1f} GiB for "
            f"its rollout buffers ({longest} states of dimension "
            f"{environment.state_dim} per rollout), more than half the "
            f"{available / 2**30:.1f} GiB of memory available; lower batch_size."
        )


def _available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux), else total memory."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    with contextlib.suppress(AttributeError, ValueError, OSError):
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return None


def _drive(loop: _Loop, folder: RunFolder | None, progress: bool) -> Run:
    """Runs ``loop`` to the end of its budget, checkpointing as configured, then
    writes the outputs: first what the search produced, then the analysis and the
    plots, so that a Ctrl-C in the later steps never loses the search."""
    config = loop.config
    path = folder.path if folder is not None else None
    every = config.checkpoint
    bar = tqdm(
        total=config.evaluations,
        initial=loop.evaluations,
        unit="eval",
        disable=not progress,
        dynamic_ncols=True,
        desc=config.name,
    )
    last_checkpoint = search_start = time.perf_counter()
    timing = {"setup_s": search_start - loop.start_wall}
    interrupted = False
    try:
        with _interrupt_guard() as flag:
            while not loop.done:
                loop.step()
                _advance(bar, loop)
                if loop.done:
                    break
                if flag["stop"]:
                    interrupted = True
                    break
                since = time.perf_counter() - last_checkpoint
                if path is not None and _checkpoint_due(every, len(loop.rows), since):
                    _checkpoint(loop, path)
                    last_checkpoint = time.perf_counter()
            if interrupted and path is not None:
                _checkpoint(loop, path)
    finally:
        bar.close()
        loop.evaluator.close()
    timing["search_s"] = time.perf_counter() - search_start
    result = Run(
        config=config,
        environment=loop.environment,
        encoder=loop.encoder,
        archive=loop.archive,
        metrics=pd.DataFrame(loop.rows, columns=_METRIC_COLUMNS),
        summary=loop.summary(),
        path=path,
        demos=loop.demos,
    )
    pending = [step for step in ("analysis", "plots") if getattr(config, step)]
    if interrupted:
        pending = []  # the search itself is unfinished: resume first
    result.summary["pending"] = pending  # shrinks as the post-run steps finish
    # Wall time of this session's phases (the one place timing is kept; a resumed
    # run's earlier sessions are in wall_time_s only).
    result.summary["timing"] = timing
    if path is not None:
        start = time.perf_counter()
        with _interrupt_guard() as flag:  # a Ctrl-C now waits for the files
            write_search_outputs(result, path)
        interrupted_writing = flag["stop"]
        timing["writing_s"] = time.perf_counter() - start
    else:
        interrupted_writing = False
    if interrupted:
        raise RunInterrupted(path)
    step = "writing"
    try:
        if interrupted_writing:
            raise KeyboardInterrupt
        if config.analysis:
            step = "analysis"
            from lfbd.analysis import analyse

            start = time.perf_counter()
            result.summary["analysis"] = analyse(result)
            pending.remove("analysis")
            timing["analysis_s"] = time.perf_counter() - start
            if path is not None:
                write_summary(result.summary, path)
        if config.plots and path is not None:
            step = "plots"
            start = time.perf_counter()
            from lfbd.plots import plot_run

            plot_run(result, path)
            pending.remove("plots")
            timing["plots_s"] = time.perf_counter() - start
            write_summary(result.summary, path)
    except KeyboardInterrupt:
        if path is None:
            raise RunInterrupted(None, f"Interrupted during the {step}.") from None
        finish = " && ".join(
            {"analysis": f"lfbd analyse {path}", "plots": f"lfbd plot {path}"}[p]
            for p in pending
        )
        raise RunInterrupted(
            path,
            f"Interrupted during the {step}; the search is complete and saved in "
            f"{path} (archive, encoder, metrics, summary)."
            + (f" Finish with: {finish}" if finish else ""),
        ) from None
    if path is not None and loop.done:
        keep = config.checkpoint is not None and config.checkpoint.keep_after_completion
        if not keep:
            shutil.rmtree(path / "checkpoints", ignore_errors=True)
    return result


def _checkpoint_due(
    every: CheckpointSection | None, iteration: int, seconds_since: float
) -> bool:
    """Whether the checkpoint schedule asks for one after ``iteration`` batches."""
    if every is None:
        return False
    by_count = bool(every.every_iterations) and iteration % every.every_iterations == 0
    by_time = bool(every.every_seconds) and seconds_since >= every.every_seconds
    return by_count or by_time


def _checkpoint(loop: _Loop, path: Path) -> None:
    keep = loop.config.checkpoint.keep if loop.config.checkpoint else 2
    write_checkpoint(
        path / "checkpoints",
        len(loop.rows),
        loop.state(),
        identity=loop.config.identity,
        keep=keep,
    )


def _demos_of(config: ExperimentConfig, environment: Environment) -> TrajectoryBatch:
    """The environment's demonstrations, or the user's from ``demos.path``."""
    if config.demos is None:
        return environment.demos()
    demos = load_demos(config.demos.path, environment.state_dim)
    return TrajectoryBatch.from_list(demos)


def _advance(bar: tqdm, loop: _Loop) -> None:
    row = loop.rows[-1]
    bar.update(loop.evaluations - bar.n)
    bar.set_postfix(
        archive=row["archive_size"], valid=row["valid_elites"], refresh=False
    )
