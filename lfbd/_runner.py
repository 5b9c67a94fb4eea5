"""`run()` and `resume()`: one LfBD experiment (Alg. 2), from its config to its run
folder.

One run: build the environment from its spec, fit the encoder on the environment's
demonstrations, evaluate ``initial_samples`` uniformly drawn policies, then ask the
emitters (through a ribs `Scheduler`) for batches of mutated
elites until the evaluation budget is spent. Every batch is rolled out, encoded and
told to the archive with the extra fields ``valid`` and ``log_likelihood``.

A run folder (its files named by [`RunLayout`][lfbd.store.RunLayout], its lock in
[`RunFolder`][lfbd.store.RunFolder]) holds ``config.yaml`` (fully resolved),
``demos.npz``, ``archive.npz``, ``encoder.json`` + ``encoder.npz``, ``metrics.csv`` (one
row per iteration), ``summary.json``, ``analysis.json`` and PNG plots;
[`load_run()`][lfbd.load_run] reads it back. The search's outputs are written before
the post-run steps (`lfbd._steps`: constraint checks, analysis, plots), which
``summary.json`` lists in ``pending`` until they are done, so an interruption there
never loses the search.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from lfbd._loop import Clock, Components, RunState, iterate
from lfbd._preflight import check_saveable
from lfbd._run import Run, load_run
from lfbd._steps import (
    POST_RUN_STEPS,
    ConstraintsStep,
    apply_steps,
    drop_checkpoints,
    unfinished_message,
)
from lfbd.callbacks import (
    Callback,
    Checkpointer,
    InterruptHandler,
    MetricsCSV,
    ProgressBar,
    RunContext,
)
from lfbd.config._loading import load_config
from lfbd.config._overrides import Override
from lfbd.config._schema import ExperimentConfig
from lfbd.config._tree import ConfigError
from lfbd.envs import Environment, EnvironmentSpec
from lfbd.errors import LfbdError, RunInterrupted, RunNotFinishedError
from lfbd.registry import _plugins as plugins
from lfbd.store._checkpoints import (
    CheckpointError,
    latest_checkpoint,
    list_checkpoints,
)
from lfbd.store._run_files import (
    is_complete,
    read_summary,
    write_inputs,
    write_search_outputs,
)
from lfbd.store._run_folder import RunFolder, RunFolderError
from lfbd.store._trajectory_files import load_demos
from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch
from lfbd.utils._memory import available_memory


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
    callbacks: Sequence[Callback] = (),
) -> Run:
    """Runs one LfBD experiment.

    Args:
        config: A YAML path, a short name (``"planning-multimodal"``), a dict or an
            [`ExperimentConfig`][lfbd.ExperimentConfig].
        overrides: Dotted-key overrides, ``["encoder.m=4", "~encoder.m"]`` or
            ``{"encoder.m": 4}`` (see [`lfbd.config`][lfbd.config]).
        out: Run folder; default ``runs/<name>``.
        seed: Replaces the config's seed.
        progress: Show a tqdm progress bar.
        save: Write the run folder (config, archive, encoder, metrics, summary,
            plots).
        overwrite: Empty ``out`` first when it holds an earlier lfbd run; without
            it a folder that holds files is refused.
        allow_import_targets: Let the config name ``"module:attr"`` import targets
            besides registered plugins (configs you wrote yourself only).
        callbacks: [`Callback`][lfbd.callbacks.Callback] objects watching the run, after
            the built-ins and the config's ``callbacks``.

    Returns:
        The finished [`Run`][lfbd.Run].

    Raises:
        lfbd.config.ConfigError: The config is invalid (nothing has been computed).
        lfbd.store.RunFolderError: ``out`` cannot be used (it holds files, is
            in use by another run, is a file or is not writable).
        RunInterrupted: Ctrl-C; the message says what was saved.
    """
    started = time.perf_counter()
    clock = Clock()  # the run's time counts from here, validation included
    config = _resolved(config, overrides, seed, allow_import_targets)
    path = Path(out) if out is not None else Path("runs") / config.name
    spec = EnvironmentSpec(config.environment.name, config.environment.kwargs)
    environment = spec.make()
    demos = _demos_of(config, environment)
    check_batch_memory(config, environment, demos)
    folder = RunFolder.create(path, overwrite=overwrite) if save else None
    try:
        components, state = _prepared(config, environment, demos, clock, folder)
        if folder is not None:
            write_inputs(demos, config, folder.layout)
        chosen = [*_callbacks(config, progress=progress, save=save), *callbacks]
        try:
            with components.evaluator:
                return _drive(components, state, folder, chosen, started)
        except CallbackStartError:
            if folder is not None:  # nothing was computed: leave no trace
                layout = folder.layout
                folder.discard(ours=[layout.config, layout.demos, layout.metrics])
            raise
    finally:
        if folder is not None:
            folder.release()


def _resolved(
    config: str | Path | Mapping[str, Any] | ExperimentConfig,
    overrides: Mapping[str, Any] | Sequence[str | Override] | None,
    seed: int | None,
    allow_import_targets: bool,
) -> ExperimentConfig:
    """The config `run()` was given, loaded, overridden and validated (an
    `ExperimentConfig` with nothing to change is used as it is)."""
    if isinstance(config, ExperimentConfig):
        if not overrides and seed is None:
            return config
        config = config.to_dict()
    return load_config(
        config, overrides, seed=seed, allow_import_targets=allow_import_targets
    )


def _prepared(
    config: ExperimentConfig,
    environment: Environment,
    demos: TrajectoryBatch,
    clock: Clock,
    folder: RunFolder | None,
) -> tuple[Components, RunState]:
    """The run's components and its fresh state, checked to be saveable before the
    search starts (a state that cannot be saved would lose the run). A failure or
    a Ctrl-C here leaves no trace in ``folder``: nothing was computed."""
    try:
        components = Components.build(config, environment, demos)
        state = RunState.fresh(components, clock)
        check_saveable(components, state, checkpoints=folder is not None)
    except BaseException as error:
        if folder is not None:
            folder.discard()
        if isinstance(error, KeyboardInterrupt):
            raise RunInterrupted(
                None,
                "Interrupted before the search started; nothing was computed yet.",
            ) from None
        raise
    return components, state


def resume(
    path: str | Path,
    *,
    progress: bool = True,
    trust_checkpoint: bool = False,
    allow_import_targets: bool = False,
    ray_address: str | None = None,
    callbacks: Sequence[Callback] = (),
) -> Run:
    """Continues the run in ``path`` from its newest intact checkpoint.

    Only the run folder is used: its ``config.yaml``, its copy of the
    demonstrations and the encoder saved in the checkpoint (no refit), so moving or
    editing the original demonstration file changes nothing. The result is the
    same as that of an uninterrupted run with the same config and seed.

    A checkpoint is a pickle, and is unpickled only when it carries this user's
    signature (see `lfbd.store._checkpoints`), unless ``trust_checkpoint``.

    ``callbacks`` are added to the run's own, as for [`run()`][lfbd.run]. A run on a
    Ray cluster resumes there only when ``ray_address`` names it again
    (``--ray-address``): a run folder never chooses the cluster to join.

    Raises:
        lfbd.store.CheckpointError: The folder holds no intact checkpoint of
            the config in its ``config.yaml``.
        lfbd.store.RunFolderError: ``path`` is not a run folder or is in use.
    """
    started = time.perf_counter()
    folder = RunFolder.open(path)
    try:
        cluster = [] if ray_address is None else [_ray_override(ray_address)]
        config = load_config(
            folder.layout.config, cluster, allow_import_targets=allow_import_targets
        )
        summary = read_summary(folder.path)
        searched = summary is not None and summary.get("completed") is True
        if searched and summary and summary.get("pending"):  # steps remain
            return finish(folder, allow_import_targets=allow_import_targets)
        if not list_checkpoints(folder.layout.checkpoints) and is_complete(folder.path):
            raise CheckpointError(
                f"The run in {folder.path} is complete; there is nothing to resume."
            )
        saved, checkpoint = latest_checkpoint(
            folder.layout.checkpoints,
            identity=config.identity,
            warn=_warn,
            trust=trust_checkpoint,
        )
        spec = EnvironmentSpec(config.environment.name, config.environment.kwargs)
        environment = spec.make()
        demos_path = folder.layout.demos
        if demos_path.is_file():
            demos = TrajectoryBatch.from_list(load_demos(demos_path))
        elif config.demos is None:  # a folder from before demos.npz was always kept
            demos = environment.demos()
        else:
            raise RunFolderError(
                f"{str(demos_path)!r} is missing: the run's own copy of its "
                "demonstrations is needed to resume it."
            )
        components = Components.build(config, environment, demos, saved["encoder"])
        state: RunState = saved["state"]
        state.clock.restart()
        _warn(
            f"lfbd: resuming {config.name} from {checkpoint.name} "
            f"({state.evaluations} evaluations done)."
        )
        chosen = [*_callbacks(config, progress=progress, save=True), *callbacks]
        with components.evaluator:
            return _drive(components, state, folder, chosen, started)
    finally:
        folder.release()


def _ray_override(address: str) -> Override:
    return Override("evaluator.address", address, source=f"--ray-address {address}")


def _warn(message: str) -> None:
    print(message, file=sys.stderr)


class CallbackStartError(LfbdError, RuntimeError):
    """A callback failed in ``on_run_start``, before the search: nothing was computed
    (a new run leaves no folder)."""

    def __init__(self, callback: Callback, error: BaseException) -> None:
        super().__init__(
            f"callback {type(callback).__name__} could not start "
            f"({type(error).__name__}: {error}); nothing was computed."
        )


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
    available = available_memory()
    if available is not None and need > available / 2:
        raise ConfigError(
            f"batch_size = {config.batch_size} needs about {need / 2**30:.1f} GiB for "
            f"its rollout buffers ({longest} states of dimension "
            f"{environment.state_dim} per rollout), more than half the "
            f"{available / 2**30:.1f} GiB of memory available; lower batch_size."
        )


def _callbacks(config: ExperimentConfig, *, progress: bool, save: bool) -> list:
    """The run's callbacks: Ctrl-C handling, then the built-ins the run asks for
    (progress bar, metrics file, checkpoints on the ``checkpoint:`` schedule and on an
    early stop), then the config's
    ``callbacks`` in their order. A built-in the config lists itself is not added
    twice."""
    listed = {section.name for section in config.callbacks}
    chosen: list[Callback] = [InterruptHandler()]
    if progress and "progress" not in listed:
        chosen.append(ProgressBar())
    if save and "metrics-csv" not in listed:
        chosen.append(MetricsCSV())
    if save and "checkpoint" not in listed:
        # Always there for a run with a folder: without a `checkpoint:` schedule it
        # writes one checkpoint only when the search is stopped early (Ctrl-C), so
        # that `lfbd run --resume` can continue it.
        every = config.checkpoint
        chosen.append(
            Checkpointer(
                every_iterations=every.every_iterations if every else None,
                every_seconds=every.every_seconds if every else None,
                keep=every.keep if every else 2,
            )
        )
    for section in config.callbacks:
        factory = plugins.load("callbacks", section.name)
        chosen.append(factory(**section.kwargs))
    return chosen


def _drive(
    components: Components,
    state: RunState,
    folder: RunFolder | None,
    callbacks: list[Callback],
    started: float,
) -> Run:
    """Iterates to the end of the budget with the callbacks watching, then writes
    the outputs: first what the search produced, then the analysis and the plots,
    so that a Ctrl-C in the later steps never loses the search. The search's
    evaluator is left open for the post-run steps, which re-simulate on it (its Ray
    workers, say), not in this process alone; the caller closes it (``with
    components.evaluator:``)."""
    config = components.config
    path = folder.path if folder is not None else None
    context = RunContext(components, state, path)
    search_start = time.perf_counter()
    timing = {"setup_s": search_start - started}
    try:
        for callback in callbacks:
            try:
                callback.on_run_start(context)
            except Exception as error:
                raise CallbackStartError(callback, error) from error
        for record in iterate(components, state):
            for callback in callbacks:
                callback.on_iteration(context, record)
            if context.stop_requested and not state.done(config):
                break
        context.interrupted = not state.done(config)
    finally:
        failed_callbacks = _end_callbacks(callbacks, context)
    interrupted = context.interrupted
    timing["search_s"] = time.perf_counter() - search_start
    result = context.as_run()
    if failed_callbacks:
        result.summary["callback_errors"] = failed_callbacks
    # An unfinished search has no post-run steps pending: it is resumed first.
    steps = [] if interrupted else [s for s in POST_RUN_STEPS if s.wanted(result)]
    if any(isinstance(c, ProgressBar) for c in callbacks):  # the re-check's bar too
        steps = [
            replace(s, progress=True) if isinstance(s, ConstraintsStep) else s
            for s in steps
        ]
    result.summary["pending"] = [step.name for step in steps]  # shrinks as they end
    # Wall time of this session's phases (the one place timing is kept; a resumed
    # run's earlier sessions are in wall_time_s only).
    result.summary["timing"] = timing
    interrupted_writing = False
    if path is not None:
        start = time.perf_counter()
        try:
            with InterruptHandler() as guard:  # a Ctrl-C now waits for the files
                write_search_outputs(
                    path,
                    config=result.config,
                    archive=result.archive,
                    encoder=result.encoder,
                    summary=result.summary,
                    qd_score_offset=result.environment.qd_score_offset,
                )
        except Exception as error:
            _keep_in_checkpoint(context)
            doing = "writing of the search's outputs"
            raise RunNotFinishedError(path, doing, error) from error
        interrupted_writing = guard.requested
        timing["writing_s"] = time.perf_counter() - start
    if interrupted:
        stopper = next((c for c in callbacks if isinstance(c, InterruptHandler)), None)
        signum = stopper.signum if stopper and stopper.signum else signal.SIGINT
        raise RunInterrupted(path, signum=signum)
    if interrupted_writing and path is not None:
        raise RunInterrupted(path, unfinished_message(path, "writing"))
    result.evaluator = components.evaluator
    try:
        apply_steps(result, steps, on_failure=lambda: _keep_in_checkpoint(context))
    finally:
        result.evaluator = None  # closed next: the returned run re-simulates here
    if path is not None and state.done(config):
        drop_checkpoints(result)
    return result


def _end_callbacks(callbacks: list[Callback], context: RunContext) -> list[str]:
    """Calls every callback's ``on_run_end``; one that raises is named on stderr and
    in the returned list, and never stops the others or loses the search."""
    failures = []
    for callback in callbacks:
        try:
            callback.on_run_end(context)
        except Exception as error:
            failure = f"{type(callback).__name__}: {type(error).__name__}: {error}"
            _warn(f"lfbd: a callback failed at the end of the search ({failure}).")
            failures.append(failure)
    return failures


def _keep_in_checkpoint(context: RunContext) -> None:
    """Writes a signed checkpoint of the finished search, so that whatever failed
    after it, ``lfbd run --resume`` can finish the run (best effort: a checkpoint
    that cannot be written either is said, not raised over the first error)."""
    try:
        Checkpointer().write(context)
    except Exception as error:  # e.g. the same full disk
        _warn(f"lfbd: could not write a checkpoint either ({error}).")


def _demos_of(config: ExperimentConfig, environment: Environment) -> TrajectoryBatch:
    """The environment's demonstrations, the user's from ``demos.path`` or those of
    the environment ``demos.environment``."""
    if config.demos is None:
        return environment.demos()
    if config.demos.path is not None:
        demos = load_demos(config.demos.path, environment.state_dim)
        return TrajectoryBatch.from_list(demos)
    section = config.demos.environment
    assert section is not None  # DemosSection holds exactly one source
    source = EnvironmentSpec(section.name, section.kwargs).make()
    if source.state_dim != environment.state_dim:
        raise ConfigError(
            f"demos.environment = {section.name!r} has {source.state_dim}-D states; "
            f"environment {config.environment.name!r} has {environment.state_dim}-D "
            "states."
        )
    return as_trajectory_batch(source.demos())


def finish(folder: RunFolder, *, allow_import_targets: bool = False) -> Run:
    """Applies the post-run steps ``summary.json`` lists as pending to the saved run
    in ``folder`` (what ``lfbd run --resume`` does once the search is saved)."""
    result = load_run(folder.path, allow_import_targets=allow_import_targets)
    pending = result.summary.get("pending") or []
    steps = [step for step in POST_RUN_STEPS if step.name in pending]
    result.summary["pending"] = [step.name for step in steps]
    print(
        f"lfbd: finishing {result.config.name}: "
        f"{', '.join(result.summary['pending'])} (its search is saved).",
        file=sys.stderr,
    )
    apply_steps(result, steps, on_failure=lambda: None)
    drop_checkpoints(result)
    return result
