"""Post-run steps: what is done with a run once its search is saved.

Each step is an object with one interface: a ``name`` (what ``summary.json`` lists in
``pending`` until the step is done), whether a run wants it, what it does to the run
(its figures go into ``run.summary``, its files into the run folder) and the command
that does it on its own. ``lfbd run`` applies
[`POST_RUN_STEPS`][lfbd.steps.POST_RUN_STEPS] in order after writing the search;
``lfbd analyse`` and ``lfbd plot`` apply one of them to a saved run with
[`apply_to_folder()`][lfbd.steps.apply_to_folder]. A new step is a subclass of
[`Step`][lfbd.steps.Step] added to the tuple.
"""

from __future__ import annotations

import abc
import json
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from lfbd.atomic import atomic_write_text
from lfbd.errors import RunInterrupted, RunNotFinishedError
from lfbd.layout import RunLayout
from lfbd.results import Run
from lfbd.run_folder import RunFolder, load_run, read_summary, write_summary

if TYPE_CHECKING:
    from lfbd.search import ConstraintQuery

__all__ = [
    "POST_RUN_STEPS",
    "AnalysisStep",
    "ConstraintsStep",
    "PlotsStep",
    "Step",
    "analyse",
    "apply_steps",
    "apply_to_folder",
    "drop_checkpoints",
    "finish",
    "plot",
    "unfinished_message",
]


class Step(abc.ABC):
    """One post-run step.

    Attributes:
        name: Its entry in ``summary.json``'s ``pending`` list, and its config flag
            (``constraints``, ``analysis``, ``plots``).
    """

    name: ClassVar[str]

    def wanted(self, run: Run) -> bool:
        """Whether ``run``'s config asks for this step (default: its config key is
        set; a step that only writes files also needs a run folder)."""
        return bool(getattr(run.config, self.name))

    @abc.abstractmethod
    def apply(self, run: Run) -> list[Path]:
        """Does the step: its figures into ``run.summary``, its files into
        ``run.path`` when the run has a folder; returns the files written."""

    @abc.abstractmethod
    def command(self, run: Run) -> str:
        """The shell command that does this step on the saved run (for the message
        of a run interrupted before it)."""


@dataclass
class ConstraintsStep(Step):
    """Re-simulates every elite in constraint environments
    ([`lfbd.search.check_constraints()`][lfbd.search.check_constraints]): by
    default the config's ``constraints``, whose figures go into the summary.

    Attributes:
        queries: Other constraint environments (what ``lfbd search RUN --constraint
            ENV`` asks); their figures stay out of the summary.
        evaluator: ``(registry name, keyword arguments)`` of the evaluator; default
            the config's ``constraint_evaluator``, else the search's.
        plots: Draw what is found; default as the run's config says.
        folder: Where the files go; default ``RUN/search``.
        found: After `apply()`: per query label, the valid elites found.
    """

    name: ClassVar[str] = "constraints"
    queries: list[ConstraintQuery] | None = None
    evaluator: tuple[str, dict[str, Any]] | None = None
    plots: bool | None = None
    folder: Path | None = None
    found: dict[str, Any] = field(default_factory=dict, init=False)

    def apply(self, run: Run) -> list[Path]:
        from lfbd.search import check_constraints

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
        )
        if self.queries is None:
            run.summary["constraints"] = results.figures
        self.found = results.found
        return results.written

    def command(self, run: Run) -> str:
        return " && ".join(
            f"lfbd search {run.path} --constraint '{json.dumps(c.model_dump())}'"
            for c in run.config.constraints
        )


def _release_the_search_evaluator(run: Run) -> None:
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
    ([`lfbd.analysis.analyse()`][lfbd.analysis.analyse]), in ``summary.json`` and
    ``analysis.json``."""

    name = "analysis"

    def apply(self, run: Run) -> list[Path]:
        from lfbd.analysis import analyse

        run.summary["analysis"] = analysis = analyse(run)
        if run.path is None:
            return []
        target = RunLayout(run.path).analysis
        atomic_write_text(target, json.dumps(analysis, indent=2) + "\n")
        return [target]

    def command(self, run: Run) -> str:
        return f"lfbd analyse {run.path}"


class PlotsStep(Step):
    """The run's plots ([`lfbd.plots.plot_run()`][lfbd.plots.plot_run]), when it has a
    folder to draw them into."""

    name = "plots"

    def wanted(self, run: Run) -> bool:
        return run.path is not None and super().wanted(run)

    def apply(self, run: Run) -> list[Path]:
        from lfbd.plots import plot_run

        return [] if run.path is None else plot_run(run, run.path)

    def command(self, run: Run) -> str:
        return f"lfbd plot {run.path}"


POST_RUN_STEPS: tuple[Step, ...] = (ConstraintsStep(), AnalysisStep(), PlotsStep())
"""The post-run steps in the order ``lfbd run`` applies them."""


def apply_to_folder(step: Step, run: Run) -> list[Path]:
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


def _loaded(run: Run | str | Path, allow_import_targets: bool) -> Run:
    if isinstance(run, Run):
        return run
    return load_run(run, allow_import_targets=allow_import_targets)


def analyse(
    run: Run | str | Path, *, allow_import_targets: bool = False
) -> dict[str, Any]:
    """What ``lfbd analyse`` does (``lfbd.analyse`` at the top level): the
    [`AnalysisStep`][lfbd.steps.AnalysisStep], written into the run's folder when
    it has one.

    Args:
        run: A run, or the path of its folder.
        allow_import_targets: Let the folder's config name ``"module:attr"`` import
            targets (folders you made yourself only).

    Returns:
        The analysis (see [`lfbd.analysis`](analysis.md)).
    """
    run = _loaded(run, allow_import_targets)
    step = AnalysisStep()
    if run.path is None:
        step.apply(run)
    else:
        apply_to_folder(step, run)
    return run.summary["analysis"]


#: What ``lfbd plot --kind`` draws.
PLOT_KINDS = ("run", "archive", "growth")


def plot(
    run: Run | str | Path,
    folder: str | Path | None = None,
    *,
    kind: str = "run",
    colour: str = "objective",
    dims: tuple[int, int] = (0, 1),
    allow_import_targets: bool = False,
) -> list[Path]:
    """What ``lfbd plot`` does (``lfbd.plot`` at the top level): a run's plots.

    Args:
        run: A run, or the path of its folder; for ``kind="growth"`` also a sweep's
            folder (``lfbd ablate``'s).
        folder: Where to draw them; default the run's (or sweep's) own folder. The
            run's plots drawn there are recorded as done in its ``summary.json``.
        kind: ``"run"``: the trajectories and the archive's growth (what
            ``lfbd run`` draws); ``"archive"``: the archive itself
            ([`archive_figure()`][lfbd.archive_views.archive_figure], into
            ``archive.png``); ``"growth"``: elites, valid elites and QD score against
            evaluations, every run of a sweep on one figure
            (``archive_growth.png``).
        colour: ``kind="archive"``: colour the elites by ``objective``, ``valid``
            or ``log_likelihood``.
        dims: ``kind="archive"``: the two measure dimensions of a grid or CVT
            archive's heatmap.
        allow_import_targets: Let the folder's config name ``"module:attr"`` import
            targets (folders you made yourself only).

    Returns:
        The paths written.

    Raises:
        ValueError: An unknown ``kind`` or ``colour``, or bad ``dims``.
    """
    if kind not in PLOT_KINDS:
        raise ValueError(f"kind {kind!r} is not one of {', '.join(PLOT_KINDS)}.")
    if kind == "growth" and not isinstance(run, Run):
        from lfbd.archive_views import plot_growth, sweep_metrics

        metrics = sweep_metrics(run)
        if not metrics:
            raise FileNotFoundError(
                f"{str(run)!r} holds no run with a metrics.csv (neither a run folder "
                "nor a sweep folder with runs/<cell>/seed<n>)."
            )
        out = Path(folder if folder is not None else run)
        return [plot_growth(metrics, RunLayout(out).archive_growth_plot)]
    run = _loaded(run, allow_import_targets)
    if kind in ("archive", "growth"):
        from lfbd.archive_views import plot_archive
        from lfbd.plots import plot_archive_growth

        into = folder if folder is not None else run.path
        if into is None:
            raise ValueError("This run has no folder: pass `folder` to draw into.")
        layout = RunLayout(into)
        if kind == "growth":
            return [plot_archive_growth(run, layout.archive_growth_plot)]
        return [plot_archive(run, layout.archive_plot, colour=colour, dims=dims)]

    from lfbd.plots import plot_run

    if folder is not None:
        return plot_run(run, folder)
    return apply_to_folder(PlotsStep(), run)


# -- applying them: nothing lost whatever fails ----------------------------------


def apply_steps(result: Run, steps: list[Step], on_failure: Callable[[], None]) -> None:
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


def drop_checkpoints(result: Run) -> None:
    """Removes a finished run's checkpoints unless its config keeps them."""
    every = result.config.checkpoint
    if result.path is not None and not (every and every.keep_after_completion):
        shutil.rmtree(RunLayout(result.path).checkpoints, ignore_errors=True)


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
