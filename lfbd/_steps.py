"""Post-run steps: what is done with a run once its search is saved.

Each step is an object with one interface: a ``name`` (what ``summary.json`` lists in
``pending`` until the step is done), whether a run wants it, what it does to the run
(its figures go into ``run.summary``, its files into the run folder) and the command
that does it on its own. ``lfbd run`` applies
[`POST_RUN_STEPS`][lfbd._steps.POST_RUN_STEPS] in order after writing the search;
``lfbd analyse`` and ``lfbd plot`` apply one of them to a saved run with
[`apply_to_folder()`][lfbd._steps.apply_to_folder]. A new step is a subclass of
[`Step`][lfbd._steps.Step] added to the tuple.
"""

from __future__ import annotations

import abc
import json
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from lfbd.errors import RunInterrupted, RunNotFinishedError
from lfbd.store._layout import RunLayout
from lfbd.store._run_files import read_summary, write_summary
from lfbd.store._run_folder import RunFolder
from lfbd.utils._atomic import atomic_write_text
from lfbd.views import RunLike

if TYPE_CHECKING:
    from lfbd.views.search import ConstraintQuery


class Step(abc.ABC):
    """One post-run step.

    Attributes:
        name: Its entry in ``summary.json``'s ``pending`` list, and its config flag
            (``constraints``, ``analysis``, ``plots``).
    """

    name: ClassVar[str]

    def wanted(self, run: RunLike) -> bool:
        """Whether ``run``'s config asks for this step (default: its config key is
        set; a step that only writes files also needs a run folder)."""
        return bool(getattr(run.config, self.name))

    @abc.abstractmethod
    def apply(self, run: RunLike) -> list[Path]:
        """Does the step: its figures into ``run.summary``, its files into
        ``run.path`` when the run has a folder; returns the files written."""

    @abc.abstractmethod
    def command(self, run: RunLike) -> str:
        """The shell command that does this step on the saved run (for the message
        of a run interrupted before it)."""


@dataclass
class ConstraintsStep(Step):
    """Re-simulates every elite in constraint environments
    ([`lfbd.views.search.check_constraints()`][lfbd.views.search.check_constraints]): by
    default the config's ``constraints``, whose figures go into the summary.

    Attributes:
        queries: Other constraint environments (what ``lfbd search RUN --constraint
            ENV`` asks); their figures stay out of the summary.
        evaluator: ``(registry name, keyword arguments)`` of the evaluator; default
            the config's ``constraint_evaluator``, else the search's.
        plots: Draw what is found; default as the run's config says.
        folder: Where the files go; default ``RUN/search``.
        progress: Show a progress bar over each query's rollouts.
        found: After `apply()`: per query label, the valid elites found.
    """

    name: ClassVar[str] = "constraints"
    queries: list[ConstraintQuery] | None = None
    evaluator: tuple[str, dict[str, Any]] | None = None
    plots: bool | None = None
    folder: Path | None = None
    progress: bool = False
    found: dict[str, Any] = field(default_factory=dict, init=False)

    def apply(self, run: RunLike) -> list[Path]:
        from lfbd.views.search import check_constraints

        _release_the_search_evaluator(run)
        folder = self.folder
        if folder is None and run.path is not None:
            folder = RunLayout(run.path).search
        results = check_constraints(
            run,
            folder,
            queries=self.queries,
            evaluator=self.evaluator,
            plots=self.plots,
            progress=self.progress,
        )
        if self.queries is None:
            run.summary["constraints"] = results.figures
        self.found = results.found
        return results.written

    def command(self, run: RunLike) -> str:
        return " && ".join(
            f"lfbd search {run.path} --constraint '{json.dumps(c.model_dump())}'"
            for c in run.config.constraints
        )


def _release_the_search_evaluator(run: RunLike) -> None:
    """Closes the search's evaluator before the constraint checks start their own (a
    Ray one would wait for the CPUs the search's actors hold), after re-simulating
    on it the valid elites that the analysis and the plots use next."""
    if run.evaluator is None:
        return
    if run.config.analysis or run.config.plots:
        run.valid_trajectories()
    evaluator, run.evaluator = run.evaluator, None
    evaluator.close()


class AnalysisStep(Step):
    """Coverage, modes and the elites beyond the demonstrations
    ([`lfbd.views.analyse()`][lfbd.views.analyse]), in ``summary.json`` and
    ``analysis.json``."""

    name = "analysis"

    def apply(self, run: RunLike) -> list[Path]:
        from lfbd.views._analysis import analyse

        run.summary["analysis"] = analysis = analyse(run)
        if run.path is None:
            return []
        target = RunLayout(run.path).analysis
        atomic_write_text(target, json.dumps(analysis, indent=2) + "\n")
        return [target]

    def command(self, run: RunLike) -> str:
        return f"lfbd analyse {run.path}"


class PlotsStep(Step):
    """The run's plots ([`lfbd.views.plot_run()`][lfbd.views.plot_run]), when it has a
    folder to draw them into."""

    name = "plots"

    def wanted(self, run: RunLike) -> bool:
        return run.path is not None and super().wanted(run)

    def apply(self, run: RunLike) -> list[Path]:
        from lfbd.views._plots import plot_run

        return [] if run.path is None else plot_run(run, run.path)

    def command(self, run: RunLike) -> str:
        return f"lfbd plot {run.path}"


POST_RUN_STEPS: tuple[Step, ...] = (ConstraintsStep(), AnalysisStep(), PlotsStep())
"""The post-run steps in the order ``lfbd run`` applies them."""


def apply_to_folder(step: Step, run: RunLike) -> list[Path]:
    """Applies ``step`` to a saved run, holding its folder, and records it done in
    ``summary.json`` (what ``lfbd analyse`` and ``lfbd plot`` do).

    Raises:
        ValueError: The run has no folder.
    """
    if run.path is None:
        raise ValueError(f"This run has no folder to write its {step.name} into.")
    with RunFolder.open(run.path) as folder:
        written = step.apply(run)
        # Only a folder that holds a whole search has a summary (written last).
        if read_summary(folder.path) is not None:
            run.summary["pending"] = [
                p for p in run.summary.get("pending", []) if p != step.name
            ]
            write_summary(run.summary, folder.path)
    return written


# -- applying them: nothing lost whatever fails ----------------------------------


def apply_steps(
    result: RunLike, steps: list[Step], on_failure: Callable[[], None]
) -> None:
    """Applies the post-run ``steps`` to ``result`` in order, each one taken off the
    summary's ``pending`` list (and ``summary.json`` rewritten) when it is done.

    A Ctrl-C or a failure of a step (a plugin raising, a full disk) loses nothing:
    the search's files are already written, the summary names what is pending (and,
    on a failure, what failed), ``on_failure`` keeps the search in a checkpoint, and
    the error says the one command that finishes the run.

    Raises:
        RunInterrupted: Ctrl-C.
        RunNotFinishedError: A step failed (a run with a folder; without one, the
            step's own error).
    """
    path, summary = result.path, result.summary
    pending: list[str] = summary.setdefault("pending", [])
    timing: dict[str, float] = summary.setdefault("timing", {})
    doing = "post-run steps"
    try:
        for step in steps:
            doing = step.name
            start = time.perf_counter()
            step.apply(result)
            pending.remove(step.name)
            timing[f"{step.name}_s"] = time.perf_counter() - start
            if path is not None:
                write_summary(summary, path)
    except KeyboardInterrupt:
        if path is None:
            raise RunInterrupted(None, f"Interrupted during the {doing}.") from None
        raise RunInterrupted(path, unfinished_message(path, doing)) from None
    except Exception as error:
        if path is None:
            raise
        summary["failed"] = {"step": doing, "error": f"{type(error).__name__}: {error}"}
        write_summary(summary, path)
        on_failure()
        raise RunNotFinishedError(path, doing, error) from error
    if summary.pop("failed", None) is not None and path is not None:
        write_summary(summary, path)


def unfinished_message(path: Path, doing: str) -> str:
    """What a run interrupted during ``doing`` after its search says."""
    return (
        f"Interrupted during the {doing}; the search is complete and saved in {path} "
        f"(archive, encoder, metrics, summary). Finish with: lfbd run --resume {path}"
    )


def drop_checkpoints(result: RunLike) -> None:
    """Removes a finished run's checkpoints unless its config keeps them."""
    every = result.config.checkpoint
    if result.path is not None and not (every and every.keep_after_completion):
        shutil.rmtree(RunLayout(result.path).checkpoints, ignore_errors=True)
