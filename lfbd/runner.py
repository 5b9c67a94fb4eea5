"""The LfBD run loop (Alg. 2) and its outputs.

One run: build the environment from its spec, fit the encoder on the environment's
demonstrations, evaluate ``initial_samples`` uniformly drawn policies, then ask the
emitters (through a ribs :class:`~ribs.schedulers.Scheduler`) for batches of mutated
elites until the evaluation budget is spent. Every batch is rolled out, encoded and
told to the archive with the extra fields ``valid`` and ``log_likelihood``.

A run folder holds ``config.yaml`` (fully resolved), ``archive.npz``,
``encoder.pkl``, ``metrics.csv`` (one row per iteration), ``summary.json`` and
PNG plots; :func:`load_run` reads it back.
"""

from __future__ import annotations

import contextlib
import json
import pickle
import signal
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from ribs.archives import ArchiveBase
from ribs.schedulers import Scheduler
from tqdm.auto import tqdm

from lfbd import plugins
from lfbd.checkpoints import latest_checkpoint, write_checkpoint
from lfbd.config import CheckpointSection, ExperimentConfig, load_config
from lfbd.encoders import Encoder
from lfbd.envs import Environment, EnvironmentSpec
from lfbd.evaluators import Evaluator, rollout_seeds
from lfbd.storage import load_archive, save_archive
from lfbd.trajectories import TrajectoryBatch
from lfbd.trajectory_files import load_demos

__all__ = ["EXTRA_FIELDS", "Run", "RunInterrupted", "load_run", "resume", "run"]

#: Fields every elite stores besides solution, objective and measures.
EXTRA_FIELDS: dict[str, tuple[tuple[int, ...], Any]] = {
    "valid": ((), np.bool_),
    "log_likelihood": ((), np.float64),
}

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


@dataclass
class Run:
    """A finished (or loaded) run.

    Attributes:
        config: The resolved experiment config.
        environment: The environment, rebuilt from the config's spec.
        encoder: The fitted encoder.
        archive: The ribs archive; elites carry ``valid`` and ``log_likelihood``.
        metrics: One row per iteration (see ``metrics.csv``).
        summary: The figures of ``summary.json``.
        path: The run folder, or None for a run kept in memory only.
        demos: The demonstrations the encoder was fitted on.
    """

    config: ExperimentConfig
    environment: Environment
    encoder: Encoder
    archive: ArchiveBase
    metrics: pd.DataFrame
    summary: dict[str, Any]
    path: Path | None = None
    demos: Any = field(default=None, repr=False)
    _valid_states: TrajectoryBatch | None = field(default=None, repr=False)

    def valid_trajectories(self) -> TrajectoryBatch:
        """States of every valid elite, in the order of ``archive.data()``.

        The elites are re-simulated on the first call and the result is kept, so the
        analysis and the plots of a run simulate them once.
        """
        if self._valid_states is None:
            data = self.archive.data(["solution", "valid"])
            solutions = data["solution"][data["valid"].astype(bool)]
            self._valid_states = self.environment.evaluate(solutions).states
        return self._valid_states


def _seeds(seed: int, n: int) -> list[int]:
    """``n`` independent 32-bit seeds derived from the run's master seed."""
    children = np.random.SeedSequence(seed).spawn(n)
    return [int(child.generate_state(1)[0]) for child in children]


def _split(total: int, parts: int) -> list[int]:
    base, extra = divmod(total, parts)
    return [base + (1 if i < extra else 0) for i in range(parts)]


class _Loop:
    """The mutable state of one run; :func:`run` drives it."""

    def __init__(self, config: ExperimentConfig) -> None:
        self.start_wall = time.perf_counter()
        self.start_cpu = time.process_time()
        self.config = config
        spec = EnvironmentSpec(config.environment.name, config.environment.kwargs)
        self.environment = spec.make()
        self.demos = _demos_of(config, self.environment)
        encoder_cls = plugins.load("encoders", config.encoder.name)
        self.encoder: Encoder = encoder_cls(**config.encoder.kwargs).fit(self.demos)
        self.measure_space = self.encoder.measure_space

        n_emitters = len(config.emitters)
        sample_seed, archive_seed, *emitter_seeds = _seeds(config.seed, 2 + n_emitters)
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
    overrides: Mapping[str, Any] | Sequence[str] | None = None,
    out: str | Path | None = None,
    seed: int | None = None,
    *,
    progress: bool = True,
    save: bool = True,
) -> Run:
    """Runs one LfBD experiment.

    Args:
        config: A YAML path, a short name (``"planning-multimodal"``), a dict or an
            :class:`~lfbd.config.ExperimentConfig`.
        overrides: Dotted-key overrides, ``["encoder.m=4"]`` or ``{"encoder.m": 4}``.
        out: Run folder; default ``runs/<name>``.
        seed: Replaces the config's seed.
        progress: Show a tqdm progress bar.
        save: Write the run folder (config, archive, encoder, metrics, summary,
            plots).

    Returns:
        The finished :class:`Run`.

    Raises:
        lfbd.config.ConfigError: The config is invalid (nothing has been computed).
    """
    if isinstance(config, ExperimentConfig):
        if overrides or seed is not None:
            config = load_config(config.to_dict(), overrides, seed=seed)
    else:
        config = load_config(config, overrides, seed=seed)
    path = Path(out) if out is not None else Path("runs") / config.name
    loop = _Loop(config)
    if save:
        path.mkdir(parents=True, exist_ok=True)
        _write_config(config, path)
        if config.demos is not None:
            _save_demos(loop.demos, path / "demos.npz")
    return _drive(loop, path if save else None, progress)


def resume(path: str | Path, *, progress: bool = True) -> Run:
    """Continues the run in ``path`` from its newest intact checkpoint.

    The result is the same as that of an uninterrupted run with the same config
    and seed.

    Raises:
        lfbd.checkpoints.CheckpointError: The folder holds no intact checkpoint.
        FileNotFoundError: ``path`` has no ``config.yaml``.
    """
    path = Path(path)
    if not (path / "config.yaml").is_file():
        raise FileNotFoundError(
            f"{str(path)!r} is not an lfbd run folder: no config.yaml."
        )
    state, checkpoint = latest_checkpoint(path / "checkpoints", warn=_warn)
    config = load_config(state["config"])
    loop = _Loop(config)
    loop.restore(state)
    _warn(
        f"lfbd: resuming {config.name} from {checkpoint.name} "
        f"({loop.evaluations} evaluations done)."
    )
    return _drive(loop, path, progress)


def _warn(message: str) -> None:
    print(message, file=sys.stderr)


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C after checkpointing; ``path`` resumes it."""

    def __init__(self, path: Path | None) -> None:
        super().__init__(
            f"Interrupted; resume with: lfbd run --resume {path}"
            if path is not None
            else "Interrupted."
        )
        self.path = path


@contextlib.contextmanager
def _interrupt_guard():
    """First SIGINT sets the returned flag (the batch in flight finishes); a second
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


def _drive(loop: _Loop, path: Path | None, progress: bool) -> Run:
    """Runs ``loop`` to the end of its budget, checkpointing as configured."""
    config = loop.config
    every = config.checkpoint
    bar = tqdm(
        total=config.evaluations,
        initial=loop.evaluations,
        unit="eval",
        disable=not progress,
        dynamic_ncols=True,
        desc=config.name,
    )
    last_checkpoint = time.perf_counter()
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
    if config.analysis and not interrupted:
        from lfbd.analysis import analyse

        result.summary["analysis"] = analyse(result)
    if path is not None:
        _write_run(result, path)
    if interrupted:
        raise RunInterrupted(path)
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
    write_checkpoint(path / "checkpoints", len(loop.rows), loop.state(), keep=keep)


def _demos_of(config: ExperimentConfig, environment: Environment) -> TrajectoryBatch:
    """The environment's demonstrations, or the user's from ``demos.path``."""
    if config.demos is None:
        return environment.demos()
    demos = load_demos(config.demos.path, environment.state_dim)
    return TrajectoryBatch.from_list(demos)


def _save_demos(demos: TrajectoryBatch, path: Path) -> None:
    np.savez_compressed(path, **{f"demo_{i:04d}": d for i, d in enumerate(demos)})


def _advance(bar: tqdm, loop: _Loop) -> None:
    row = loop.rows[-1]
    bar.update(loop.evaluations - bar.n)
    bar.set_postfix(
        archive=row["archive_size"], valid=row["valid_elites"], refresh=False
    )


def _write_config(config: ExperimentConfig, path: Path) -> None:
    (path / "config.yaml").write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))


def _write_run(result: Run, path: Path) -> None:
    """Writes the outputs of a run whose folder and ``config.yaml`` already exist."""
    config = result.config
    save_archive(
        path / "archive.npz",
        result.archive,
        archive_type=config.archive.name,
        archive_kwargs=config.archive.kwargs,
        encoder=config.encoder.name,
        measure_space=result.encoder.measure_space,
        extra_fields=EXTRA_FIELDS,
        qd_score_offset=result.environment.qd_score_offset,
    )
    with open(path / "encoder.pkl", "wb") as handle:
        pickle.dump(result.encoder, handle)
    result.metrics.to_csv(path / "metrics.csv", index=False)
    if config.plots:
        from lfbd.plots import plot_run

        plot_run(result, path)
    # Written last: a run folder with a summary is a finished run.
    (path / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")


def load_run(path: str | Path) -> Run:
    """Reads a run folder written by :func:`run`.

    Returns:
        A :class:`Run` whose ``archive`` is a ribs archive with fields ``valid`` and
        ``log_likelihood``, ``encoder`` the fitted encoder and ``environment`` rebuilt
        from the config.

    Raises:
        FileNotFoundError: ``path`` is not a run folder.
    """
    path = Path(path)
    for name in ("config.yaml", "archive.npz", "encoder.pkl"):
        if not (path / name).is_file():
            raise FileNotFoundError(
                f"{str(path)!r} is not an lfbd run folder: no {name}."
            )
    config = load_config(yaml.safe_load((path / "config.yaml").read_text()))
    environment = EnvironmentSpec(
        config.environment.name, config.environment.kwargs
    ).make()
    with open(path / "encoder.pkl", "rb") as handle:
        encoder = pickle.load(handle)
    metrics_path, summary_path = path / "metrics.csv", path / "summary.json"
    return Run(
        config=config,
        environment=environment,
        encoder=encoder,
        archive=load_archive(path / "archive.npz"),
        metrics=pd.read_csv(metrics_path) if metrics_path.is_file() else pd.DataFrame(),
        summary=json.loads(summary_path.read_text()) if summary_path.is_file() else {},
        path=path,
        demos=TrajectoryBatch.from_list(load_demos(path / "demos.npz"))
        if (path / "demos.npz").is_file()
        else environment.demos(),
    )
