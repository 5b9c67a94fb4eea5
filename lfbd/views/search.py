"""Post-hoc search over a trained archive (Sec. 4.2, Sec. 5, Fig. 10, App. A.3.2).

Each search takes a [`Run`][lfbd.Run] (what [`lfbd.load_run()`][lfbd.load_run] gives)
and returns a pandas DataFrame of elites in the layout of ribs' ``ArchiveDataFrame``
(``solution_*``, ``objective``, ``measures_*``, ``valid``, ``log_likelihood``,
``index``), best first, plus the columns the search adds.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import ValidationError

from lfbd.config._plugin_sections import check_plugin_section
from lfbd.config._schema import environment_section
from lfbd.envs import Environment, EnvironmentSpec, Rollouts
from lfbd.evaluators import Evaluator
from lfbd.store._trajectory_files import load_trajectory, validate_trajectory
from lfbd.trajectories import TrajectoryBatch
from lfbd.views._run_like import RunLike, resimulate

__all__ = [
    "DISTANCES",
    "ConstraintQuery",
    "ConstraintResults",
    "by_constraint",
    "by_likelihood",
    "check_constraints",
    "closest_to_demo",
    "disagreement_bound",
    "measures",
    "recheck_rows",
    "solutions",
    "trajectories",
]

#: Distances between codes that [`closest_to_demo()`][lfbd.views.search.closest_to_demo]
#: understands: the encoder's own distance, the share of differing positions, or
#: (continuous codes only) the straight-line distance.
DISTANCES = ("encoder", "hamming", "euclidean")


def _frame(run: RunLike) -> pd.DataFrame:
    # ribs builds the frame a column at a time; copying consolidates it (pandas
    # warns about every later column added to a frame of 200 blocks).
    return pd.DataFrame(run.archive.data(return_type="pandas")).copy()


def _field(frame: pd.DataFrame, field: str) -> np.ndarray:
    """``(n, dim)`` array of a vector field from its ``field_0 .. field_k`` columns."""
    columns = sorted(
        (c for c in frame.columns if c.startswith(f"{field}_")),
        key=lambda c: int(c.rsplit("_", 1)[1]),
    )
    return frame[columns].to_numpy()


def _rollout_seeds(frame: pd.DataFrame) -> np.ndarray | None:
    """The elites' rollout seeds, or None for archives from before they were kept."""
    if "rollout_seed" not in frame.columns:
        return None
    return frame["rollout_seed"].to_numpy(dtype=np.uint64)


def solutions(frame: pd.DataFrame) -> np.ndarray:
    """``(n, solution_dim)`` solutions of a search result (``solution_*`` columns)."""
    return _field(frame, "solution")


def measures(frame: pd.DataFrame) -> np.ndarray:
    """``(n, d_z)`` codes of a search result (``measures_*`` columns)."""
    return _field(frame, "measures")


def trajectories(
    run: RunLike, frame: pd.DataFrame, environment: Environment | None = None
) -> TrajectoryBatch:
    """The state trajectories of a search result's elites, re-simulated."""
    env = as_environment(environment) if environment is not None else run.environment
    return resimulate(env, solutions(frame), _rollout_seeds(frame)).states


def as_environment(
    environment: Environment | EnvironmentSpec | str | Mapping,
    *,
    allow_import_targets: bool = False,
) -> Environment:
    """An environment from itself, a spec, a registry name, an experiment's name
    (the environment that experiment runs, e.g. ``franka-multimodal``) or ``{name:
    ..., **kw}``.

    A name (or mapping) is checked like a config section: registered environments
    only, unless ``allow_import_targets``; its keys against the environment's
    parameters.
    """
    if isinstance(environment, Environment):
        return environment
    return constraint_spec(
        environment, allow_import_targets=allow_import_targets
    ).make()


def constraint_spec(
    environment: Environment | EnvironmentSpec | str | Mapping,
    *,
    allow_import_targets: bool = False,
) -> EnvironmentSpec:
    """The spec of a constraint environment given as in
    [`as_environment()`][lfbd.views.search.as_environment] (what an evaluator needs to
    build it on its workers); an environment object
    has no spec and is refused."""
    if isinstance(environment, EnvironmentSpec):
        return environment
    if isinstance(environment, Environment):
        raise ValueError(
            "An environment object cannot be rebuilt on workers; give its spec, "
            "registry name or {name: ..., ...} mapping."
        )
    try:
        section = environment_section(environment)
    except (ValueError, ValidationError) as error:
        reason = (
            error.errors()[0]["msg"] if isinstance(error, ValidationError) else error
        )
        raise ValueError(f"Constraint environment: {reason}.") from error
    check_plugin_section(
        "environments",
        section,
        "constraint",
        allow_import_targets=allow_import_targets,
    )
    return EnvironmentSpec(section.name, section.kwargs)


def resimulate_in(
    run: RunLike,
    environment: Environment | EnvironmentSpec | str | Mapping[str, Any],
    *,
    evaluator: Evaluator | None = None,
    rows: np.ndarray | None = None,
    progress: str | None = None,
) -> tuple[pd.DataFrame, Rollouts]:
    """Every elite of ``run`` (or those of ``rows``) re-simulated in another
    environment, with its seed.

    Args:
        run: A loaded run.
        environment: As for [`as_environment()`][lfbd.views.search.as_environment].
        evaluator: Where the rollouts run, built on ``environment``'s spec (Ray
            actors, say); by default in this process.
        rows: ``(n_elites,)`` bools in archive order: re-simulate these elites
            only ([`recheck_rows()`][lfbd.views.search.recheck_rows]); all by
            default.
        progress: With an ``evaluator``, the label of a tqdm bar over the
            rollouts, which then run in batches of `PROGRESS_BATCH` per worker
            (None: no bar, one batch).

    Returns:
        The archive frame (its ``rows``) with ``constraint_valid`` and
        ``constraint_reward`` columns, and the ``n`` rollouts in the frame's order.

    Raises:
        ValueError: The environment takes another number of parameters.
    """
    frame = _frame(run)
    if rows is not None:
        frame = frame[np.asarray(rows, dtype=bool)]
    env = as_environment(environment)
    if env.param_dim != run.environment.param_dim:
        raise ValueError(
            f"The constraint environment takes {env.param_dim} parameters; the "
            f"archive's policies have {run.environment.param_dim}."
        )
    if not np.array_equal(env.param_bounds, run.environment.param_bounds):
        warnings.warn(
            f"The constraint environment's parameter bounds "
            f"{env.param_bounds.tolist()} differ from the run's "
            f"{run.environment.param_bounds.tolist()}: are the parameters the same "
            "thing in both (for the planning toy and the Franka arm, use the toy's "
            "param_space: unit)?",
            stacklevel=2,
        )
    if frame.empty:
        empty = TrajectoryBatch.from_array(np.empty((0, 1, env.state_dim)))
        rollouts = Rollouts(empty, np.zeros(0), np.zeros(0, dtype=bool))
    elif evaluator is not None:
        seeds = _rollout_seeds(frame)
        if seeds is None:
            seeds = np.zeros(len(frame), dtype=np.uint64)
        rollouts = _evaluate(evaluator, solutions(frame), seeds, progress)
    else:
        rollouts = resimulate(env, solutions(frame), _rollout_seeds(frame))
    frame = frame.assign(
        constraint_valid=rollouts.valid, constraint_reward=rollouts.reward
    )
    return frame, rollouts


#: Rollouts per evaluator call and per worker when a re-simulation shows its
#: progress: seconds of highway-env per worker, so that the bar moves and the wait
#: for a batch's slowest chunk stays a small share of the batch.
PROGRESS_BATCH = 1000


def _evaluate(
    evaluator: Evaluator, params: np.ndarray, seeds: np.ndarray, progress: str | None
) -> Rollouts:
    """``evaluator.evaluate(params, seeds)``, under a progress bar labelled
    ``progress`` in batches of `PROGRESS_BATCH` per worker (one call without)."""
    size = PROGRESS_BATCH * max(1, int(getattr(evaluator, "workers", 1)))
    if progress is None or len(params) <= size:
        return evaluator.evaluate(params, seeds)
    from tqdm.auto import tqdm

    parts = []
    with tqdm(
        total=len(params), unit="rollout", desc=progress, dynamic_ncols=True
    ) as bar:
        for start in range(0, len(params), size):
            batch = slice(start, start + size)
            parts.append(evaluator.evaluate(params[batch], seeds[batch]))
            bar.update(len(params[batch]))
    return Rollouts.concatenate(parts)


def by_constraint(
    run: RunLike,
    environment: Environment | EnvironmentSpec | str | Mapping[str, Any],
    *,
    evaluator: Evaluator | None = None,
) -> pd.DataFrame:
    """Elites still valid in a modified environment (a new constraint).

    Every elite is re-simulated in ``environment`` (an environment, a spec, a registry
    name such as ``"planning-second-obstacle"``, an experiment's name such as
    ``"franka-multimodal"`` or ``{"name": ..., **kwargs}``), in this process or on
    ``evaluator`` (see [`resimulate_in()`][lfbd.views.search.resimulate_in]).

    Returns:
        The elites valid there, with ``constraint_reward`` (their reward in the new
        environment), ordered by it, best first.
    """
    frame, _ = resimulate_in(run, environment, evaluator=evaluator)
    return valid_there(frame)


def write_constraint_results(
    run: RunLike,
    environment: Environment | EnvironmentSpec,
    frame: pd.DataFrame,
    rollouts: Rollouts,
    folder: Path,
    stem: str,
    *,
    label: str,
    n: int | None = None,
    plots: bool = True,
    side_by_side: bool = False,
) -> tuple[pd.DataFrame, list[Path]]:
    """Writes what a constraint search found: the elites valid there as
    ``<stem>.csv`` / ``.json`` in ``folder`` and, with ``plots``, their trajectories
    there (``<stem>.png``; with ``side_by_side`` also beside the run's own,
    ``<stem>-side-by-side.png``).

    Args:
        run: The run searched.
        environment: The constraint environment, or its spec (built only to draw
            the plots' scene).
        frame: [`resimulate_in()`][lfbd.views.search.resimulate_in]'s frame and
            ``rollouts``.
        rollouts: The rollouts in ``frame``'s order.
        folder: Where the files go (``RUN/search``).
        stem: Their name; a free variant is taken when an earlier search used it.
        label: The constraint's name in the plots' titles.
        n: Keep the ``n`` best only (all by default).

    Returns:
        The valid elites written, best there first, and the files written.
    """
    from lfbd.store._run_files import write_search_results
    from lfbd.views._plots import plot_search, plot_transfer

    valid = valid_there(frame)
    found = valid if n is None else valid.head(n)
    stem = write_search_results(folder, stem, found)
    written = [folder / f"{stem}.csv", folder / f"{stem}.json"]
    if not plots:
        return found, written
    if isinstance(environment, EnvironmentSpec):
        environment = environment.make()
    states = [rollouts.states[i] for i in frame.index.get_indexer(found.index)]
    title = f"{len(valid)} of {len(frame)} elites valid in {label}"
    if len(found) < len(valid):
        title += f"; the {len(found)} best"
    title += ",\nranked by their reward there"
    written.append(
        plot_search(
            environment,
            states,
            folder / f"{stem}.png",
            values=found["constraint_reward"].to_numpy(),
            value_label="reward there",
            cmap="plasma",
            title=title,
        )
    )
    if side_by_side:
        written.append(
            plot_transfer(
                run,
                environment,
                states,
                folder / f"{stem}-side-by-side.png",
                title=f"{run.config.name}: {title}",
            )
        )
    return found, written


@dataclass(frozen=True)
class ConstraintQuery:
    """One constraint environment to re-simulate a run's elites in, and how what
    is found there is written.

    Attributes:
        spec: The constraint environment.
        label: Its name in the figures and the plots' titles.
        stem: The name of its files (``<stem>.csv``, ``.json``, ``.png``).
        n: Keep the ``n`` best valid elites only (all by default).
        side_by_side: Also draw them beside the run's own (``<stem>-side-by-side.png``).
        recheck: Which elites are re-simulated: ``"all"``, or, for a re-check of
            the run's own environment, every elite the run calls valid plus this
            many of the others ([`recheck_rows()`][lfbd.views.search.recheck_rows]).
    """

    spec: EnvironmentSpec
    label: str
    stem: str
    n: int | None = None
    side_by_side: bool = True
    recheck: int | Literal["all"] = "all"


@dataclass
class ConstraintResults:
    """What [`check_constraints()`][lfbd.views.search.check_constraints] found.

    Attributes:
        figures: Per query label: ``elites`` re-simulated, ``valid_solutions`` valid
            there, ``valid_in_both`` valid in the run's environment too,
            ``valid_only_there`` and ``valid_only_here``; for a query that
            re-checked a sample (``recheck`` a number), also ``unchecked`` (elites
            the run calls not valid that were not re-simulated, counted as not
            valid there), ``disagreements`` (re-simulated elites whose validity
            differs) and ``disagreement_bound_95`` (a 95 % upper bound on the share
            of the unchecked elites that would be valid there,
            [`disagreement_bound()`][lfbd.views.search.disagreement_bound]).
        found: Per query label: the valid elites written, best there first.
        written: The files written.
    """

    figures: dict[str, dict[str, float]] = field(default_factory=dict)
    found: dict[str, pd.DataFrame] = field(default_factory=dict)
    written: list[Path] = field(default_factory=list)


def config_queries(run: RunLike) -> list[ConstraintQuery]:
    """The queries of the run's config's ``constraints`` (a repeated environment is
    labelled ``-2``, ``-3``, ...), written as ``constraint-<label>``; one naming the
    run's own environment is a re-check, under the config's ``recheck``."""
    config = run.config
    queries: list[ConstraintQuery] = []
    for section in config.constraints:
        label, k = section.name, 2
        while any(query.label == label for query in queries):
            label, k = f"{section.name}-{k}", k + 1
        spec = EnvironmentSpec(section.name, section.kwargs)
        own = section.name == config.environment.name
        queries.append(
            ConstraintQuery(
                spec,
                label,
                f"constraint-{label}",
                recheck=config.recheck if own else "all",
            )
        )
    return queries


#: The random stream of a sampled re-check, beside the run's seed.
_RECHECK_STREAM = 0x7EC4EC


def recheck_rows(valid: np.ndarray, others: int, seed: int) -> np.ndarray:
    """Which elites a sampled re-check re-simulates: every valid one, and ``others``
    of the rest drawn uniformly without replacement (all of them if fewer).

    Args:
        valid: ``(n_elites,)`` bools, whether the run calls each elite valid.
        others: How many of the not-valid elites to draw.
        seed: The run's seed (the draw is the same each time for a run).

    Returns:
        ``(n_elites,)`` bools, the elites to re-simulate.
    """
    valid = np.asarray(valid, dtype=bool)
    rows = valid.copy()
    rest = np.flatnonzero(~valid)
    if others >= len(rest):
        rows[rest] = True
        return rows
    rng = np.random.default_rng([seed, _RECHECK_STREAM])
    rows[rng.choice(rest, size=others, replace=False)] = True
    return rows


def disagreement_bound(found: int, drawn: int, confidence: float = 0.95) -> float:
    """The one-sided Clopper–Pearson upper bound on a rate: ``found`` of ``drawn``
    uniformly drawn elites disagreed, so the share of the undrawn that would is at
    most this, with that confidence (0 of 2000 gives 0.0015). 1.0 when nothing was
    drawn, or every drawn elite disagreed."""
    from scipy.stats import beta

    if found >= drawn:
        return 1.0
    return float(beta.ppf(confidence, found + 1, drawn - found))


def check_constraints(
    run: RunLike,
    folder: Path | None = None,
    *,
    queries: list[ConstraintQuery] | None = None,
    evaluator: tuple[str, Mapping[str, Any]] | None = None,
    plots: bool | None = None,
    progress: bool = False,
) -> ConstraintResults:
    """Re-simulates the elites of ``run`` in each constraint environment (every
    elite, or a re-check's sample, as each query's ``recheck`` says): the
    ``constraints`` post-run step, and ``lfbd search RUN --constraint ENV``.

    Args:
        run: The run.
        folder: Where the valid elites of each query are written (``RUN/search``);
            None writes nothing.
        queries: The constraint environments; default the run's config's
            ([`config_queries()`][lfbd.views.search.config_queries]).
        evaluator: ``(registry name, keyword arguments)`` of the evaluator the
            rollouts run on; default the config's ``constraint_evaluator``, or
            the search's evaluator (its Ray workers, say) when it has none.
        plots: Draw what was found; default as the run's config says.
        progress: Show a progress bar over each query's rollouts.
    """
    from lfbd.registry import _plugins as plugins

    config = run.config
    section = config.constraint_evaluator or config.evaluator
    name, kwargs = evaluator or (section.name, section.kwargs)
    factory = plugins.load("evaluators", name)
    results = ConstraintResults()
    for query in config_queries(run) if queries is None else queries:
        rows = None
        if query.recheck != "all":
            valid = np.asarray(run.archive.data("valid"), dtype=bool)
            rows = recheck_rows(valid, query.recheck, config.seed)
        with factory(query.spec, **kwargs) as on:
            bar = f"{'re-check' if rows is not None else 'constraint'}: {query.label}"
            frame, rollouts = resimulate_in(
                run,
                query.spec,
                evaluator=on,
                rows=rows,
                progress=bar if progress else None,
            )
        here = frame["valid"].to_numpy(dtype=bool)
        there = frame["constraint_valid"].to_numpy(dtype=bool)
        figures: dict[str, float] = {
            "elites": len(frame),
            "valid_solutions": int(there.sum()),
            "valid_in_both": int((here & there).sum()),
            "valid_only_there": int((there & ~here).sum()),
            "valid_only_here": int((here & ~there).sum()),
        }
        if rows is not None:
            unchecked = int((~rows).sum())
            drawn, found = int((~here).sum()), int((there & ~here).sum())
            figures["unchecked"] = unchecked
            figures["disagreements"] = int((here != there).sum())
            figures["disagreement_bound_95"] = (
                disagreement_bound(found, drawn) if unchecked else 0.0
            )
        results.figures[query.label] = figures
        if folder is None:
            results.found[query.label] = valid_there(frame)
            continue
        found, written = write_constraint_results(
            run,
            query.spec,
            frame,
            rollouts,
            folder,
            query.stem,
            label=query.label,
            n=query.n,
            plots=config.plots if plots is None else plots,
            side_by_side=query.side_by_side,
        )
        results.found[query.label] = found
        results.written += written
    return results


def valid_there(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows of a [`resimulate_in()`][lfbd.views.search.resimulate_in] frame valid in
    the constraint
    environment (without the ``constraint_valid`` column), best there first."""
    kept = frame[frame["constraint_valid"].to_numpy(dtype=bool)]
    kept = kept.drop(columns="constraint_valid")
    return kept.sort_values("constraint_reward", ascending=False, kind="stable")


def code_distances(
    run: RunLike, codes: np.ndarray, query: np.ndarray, distance: str = "encoder"
) -> np.ndarray:
    """``(n,)`` distances from ``(n, d_z)`` codes to one ``(d_z,)`` query code."""
    if distance == "encoder":
        return np.asarray(run.encoder.distance(codes, query[None, :]))
    if distance == "euclidean":
        if run.encoder.measure_space.discrete:
            raise ValueError(
                f"The euclidean distance compares continuous codes; the codes of "
                f"encoder {run.config.encoder.name!r} are discrete (component "
                "indices), so use distance 'encoder' or 'hamming'."
            )
        return np.linalg.norm(codes - query[None, :], axis=1)
    if distance == "hamming":
        return np.mean(codes != query[None, :], axis=1)
    raise ValueError(
        f"Unknown distance {distance!r}; choose one of {', '.join(DISTANCES)}."
    )


def closest_to_demo(
    run: RunLike,
    demo: np.ndarray | str | Path,
    n: int = 5,
    *,
    distance: Literal["encoder", "hamming", "euclidean"] = "encoder",
    valid_only: bool = False,
) -> pd.DataFrame:
    """The ``n`` elites whose codes are closest to a demonstration's (Alg. 3).

    Args:
        run: A loaded run.
        demo: A ``(T, state_dim)`` state trajectory, or a ``.npy`` / ``.npz`` /
            ``.csv`` file holding one.
        n: Number of elites returned.
        distance: ``"encoder"`` (the encoder's own distance; for the GMM encoders
            the mean Bhattacharyya distance between position-matched mixture
            components), ``"hamming"`` (share of code positions that differ) or
            ``"euclidean"`` (continuous codes only: on component indices it would
            mean nothing).
        valid_only: Search valid elites only.

    Returns:
        The closest elites with a ``distance`` column, closest first (ties: higher
        objective first). ``frame.attrs["query_code"]`` holds the demo's code.

    Raises:
        lfbd.store.TrajectoryFileError: The demonstration is malformed.
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}.")
    state_dim = run.environment.state_dim
    if isinstance(demo, str | Path):
        states = load_trajectory(demo, state_dim)
    else:
        states = validate_trajectory(demo, state_dim, "the demonstration")
    query = run.encoder.encode([states])[0]
    frame = _frame(run)
    if valid_only:
        frame = frame[frame["valid"]]
    frame = frame.assign(distance=code_distances(run, measures(frame), query, distance))
    frame = frame.sort_values(
        ["distance", "objective"], ascending=[True, False], kind="stable"
    ).head(n)
    frame.attrs["query_code"] = query.tolist()
    return frame


def by_likelihood(
    run: RunLike, n: int = 10, most: bool = True, valid_only: bool = True
) -> pd.DataFrame:
    """The ``n`` most (or least) likely elites under the demonstrations' mixture."""
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}.")
    frame = _frame(run)
    if valid_only:
        frame = frame[frame["valid"]]
    return frame.sort_values("log_likelihood", ascending=not most, kind="stable").head(
        n
    )
