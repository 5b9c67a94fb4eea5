"""Conformance checks for plugins, in the manner of scikit-learn's ``check_estimator``.

Each ``*_checks`` function returns the named checks of one plugin group; the matching
``check_*`` runs them all and raises [`ConformanceError`][lfbd.testing.ConformanceError]
naming the first broken promise and what to fix.
[`parametrize_with_checks()`][lfbd.testing.parametrize_with_checks] turns them into one
pytest case per (plugin, check):

```python
from lfbd.testing import check_encoder, check_environment, parametrize_with_checks

check_environment("planning")                       # a registry name or an instance
check_encoder(MyEncoder(n_clusters=8), demos)

@parametrize_with_checks([environment_checks("mything")])
def test_conformance(check):
    check()
```

Checks: environments (parameter bounds, rollout shapes and dtypes, determinism under the
given seeds, batch-split invariance, rebuild from the spec, demonstrations where it
ships some, bad parameters refused), encoders (``NotFittedError`` before ``fit``,
``fit`` returns self, code shapes, codes inside ``measure_space``, determinism, batch-
split invariance, the save/load round trip without pickle, distances, wrong state
dimension refused), archive factories (a ribs archive, add and retrieve, a failed add
changes nothing, ``clear`` during iteration raises, ``index_of_single`` agrees with
``index_of``), emitter factories (``ask`` within the bounds), evaluators (the
environment's own rollouts, in order) and callbacks (hooks called in a real run).
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from lfbd import plugins
from lfbd.encoders import Encoder, load_encoder, save_encoder
from lfbd.envs import Environment, EnvironmentSpec, NoDemonstrationsError, Rollouts
from lfbd.measure_space import MeasureSpace
from lfbd.seeding import rollout_seeds
from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch

__all__ = [
    "Check",
    "ConformanceError",
    "archive_factory_checks",
    "callback_checks",
    "check_archive_factory",
    "check_callback",
    "check_emitter_factory",
    "check_encoder",
    "check_environment",
    "check_evaluator",
    "emitter_factory_checks",
    "encoder_checks",
    "environment_checks",
    "evaluator_checks",
    "parametrize_with_checks",
]


class ConformanceError(AssertionError):
    """A plugin breaks a promise of its interface; the message says which and how
    to fix it."""


@dataclass(frozen=True)
class Check:
    """One named check of one plugin; call it to run it.

    Attributes:
        plugin: What is checked, for messages and test ids.
        name: The promise checked, e.g. ``"batch_split_invariance"``.
        run: Raises [`ConformanceError`][lfbd.testing.ConformanceError] when the promise
            is broken.
    """

    plugin: str
    name: str
    run: Callable[[], None]

    def __call__(self) -> None:
        try:
            self.run()
        except ConformanceError as error:
            raise ConformanceError(f"{self.plugin} [{self.name}]: {error}") from None

    @property
    def id(self) -> str:
        return f"{self.plugin}-{self.name}"


def _run_all(checks: list[Check]) -> None:
    for check in checks:
        check()


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConformanceError(message)


def _same_rollouts(a: Rollouts, b: Rollouts) -> bool:
    return (
        np.array_equal(a.states.offsets, b.states.offsets)
        and np.array_equal(a.states.states, b.states.states)
        and np.array_equal(a.reward, b.reward)
        and np.array_equal(a.valid, b.valid)
    )


# -- environments --------------------------------------------------------------------


def environment_checks(
    environment: Environment | EnvironmentSpec | str, *, n: int = 24, seed: int = 0
) -> list[Check]:
    """The checks of an environment: a registry name, an
    [`EnvironmentSpec`][lfbd.envs.EnvironmentSpec]
    (both also checked for a rebuild from the spec) or an instance."""
    spec: EnvironmentSpec | None = None
    if isinstance(environment, str):
        spec = EnvironmentSpec(environment)
    elif isinstance(environment, EnvironmentSpec):
        spec = environment
    env: Environment = spec.make() if spec is not None else environment  # type: ignore[assignment]
    label: str = spec.name if spec is not None else type(env).__name__
    seeds = rollout_seeds(seed, 0, n)
    drawn: list[np.ndarray] = []

    def batch_of_params() -> np.ndarray:
        """``(n, param_dim)`` parameters within the bounds, drawn once when needed."""
        if not drawn:
            bounds = np.asarray(env.param_bounds, dtype=np.float64)
            rng = np.random.default_rng(seed)
            drawn.append(
                rng.uniform(bounds[:, 0], bounds[:, 1], size=(n, env.param_dim))
            )
        return drawn[0]

    def bounds_shape() -> None:
        bounds = np.asarray(env.param_bounds, dtype=np.float64)
        _require(
            bounds.shape == (env.param_dim, 2),
            f"param_bounds has shape {bounds.shape}; it must be (param_dim, 2) = "
            f"({env.param_dim}, 2): one (low, high) row per parameter.",
        )
        _require(bool(np.all(bounds[:, 0] < bounds[:, 1])), "every low must be < high.")

    def rollout_shapes() -> None:
        out = env.evaluate(batch_of_params(), seeds)
        _require(isinstance(out, Rollouts), "evaluate must return lfbd.envs.Rollouts.")
        _require(len(out) == n, f"evaluate returned {len(out)} rollouts for {n}.")
        _require(
            out.reward.shape == (n,) and out.reward.dtype.kind == "f",
            f"reward must be a float (n,) array, got {out.reward.dtype} "
            f"{out.reward.shape}.",
        )
        _require(bool(np.all(np.isfinite(out.reward))), "rewards must be finite.")
        _require(
            out.valid.shape == (n,) and out.valid.dtype == np.bool_,
            f"valid must be a bool (n,) array, got {out.valid.dtype} "
            f"{out.valid.shape}.",
        )
        _require(
            out.states.state_dim == env.state_dim,
            f"states have dimension {out.states.state_dim}, state_dim says "
            f"{env.state_dim}.",
        )
        _require(bool(np.all(out.states.lengths >= 1)), "every rollout needs a state.")

    def deterministic() -> None:
        _require(
            _same_rollouts(
                env.evaluate(batch_of_params(), seeds),
                env.evaluate(batch_of_params(), seeds),
            ),
            "the same parameters and seeds gave different rollouts; draw every "
            "random number from the seeds evaluate() receives.",
        )

    def batch_split_invariance() -> None:
        batch = batch_of_params()
        whole = env.evaluate(batch, seeds)
        half = n // 2
        parts = Rollouts.concatenate(
            [
                env.evaluate(batch[:half], seeds[:half]),
                env.evaluate(batch[half:], seeds[half:]),
            ]
        )
        _require(
            _same_rollouts(whole, parts),
            "evaluating the batch whole and in two halves gave different rollouts; "
            "a rollout may depend on its own parameters and seed only.",
        )

    def demos() -> None:
        try:
            shipped = env.demos()
        except NoDemonstrationsError:
            return  # the config must give demos: {path: ...}; nothing to check
        except NotImplementedError:
            raise ConformanceError(
                "demos() raised NotImplementedError; an environment without "
                "demonstrations of its own keeps the default demos(), which raises "
                "lfbd.envs.NoDemonstrationsError."
            ) from None
        demonstrations = as_trajectory_batch(shipped)
        _require(len(demonstrations) > 0, "demos() returned no demonstration.")
        _require(
            demonstrations.state_dim == env.state_dim,
            f"demonstrations have dimension {demonstrations.state_dim}, state_dim "
            f"says {env.state_dim}.",
        )

    def rejects_bad_params() -> None:
        try:
            env.evaluate(np.zeros((2, env.param_dim + 1)), rollout_seeds(seed, 0, 2))
        except ValueError:
            return
        raise ConformanceError(
            "evaluate accepted parameters of the wrong dimension; raise ValueError "
            "(Environment.check_params does it)."
        )

    checks = [
        Check(label, "param_bounds_shape", bounds_shape),
        Check(label, "rollout_shapes_and_dtypes", rollout_shapes),
        Check(label, "deterministic_under_seeds", deterministic),
        Check(label, "batch_split_invariance", batch_split_invariance),
        Check(label, "demonstrations", demos),
        Check(label, "rejects_bad_params", rejects_bad_params),
    ]
    if spec is not None:

        def rebuild_from_spec() -> None:
            try:
                text = yaml.safe_dump(dict(spec.kwargs))
            except yaml.YAMLError as error:
                raise ConformanceError(
                    f"the spec's keyword arguments are not plain YAML data ({error}); "
                    "Ray workers rebuild the environment from name + kwargs."
                ) from None
            _require(
                yaml.safe_load(text) == dict(spec.kwargs) or not spec.kwargs,
                "the spec's keyword arguments must survive YAML (Ray workers rebuild "
                "the environment from name + kwargs).",
            )
            again = EnvironmentSpec(spec.name, yaml.safe_load(text) or {}).make()
            _require(
                _same_rollouts(
                    env.evaluate(batch_of_params(), seeds),
                    again.evaluate(batch_of_params(), seeds),
                ),
                "an environment rebuilt from its spec rolls out differently.",
            )

        checks.append(Check(label, "rebuild_from_spec", rebuild_from_spec))
    return checks


def check_environment(environment, **kwargs) -> None:
    """Runs [`environment_checks()`][lfbd.testing.environment_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    _run_all(environment_checks(environment, **kwargs))


# -- encoders ------------------------------------------------------------------------


def encoder_checks(
    encoder: Encoder, demos: Any = None, *, name: str | None = None
) -> list[Check]:
    """The checks of an encoder: an unfitted instance (it is cloned for each check)
    and the demonstrations to fit it on (default: the ``planning`` environment's).

    Args:
        encoder: An unfitted encoder.
        demos: Demonstrations (any form
            [`TrajectoryBatch`][lfbd.trajectories.TrajectoryBatch] accepts).
        name: Its registry name, for the save/load round trip (default: it is
            registered under a temporary name for the check).
    """
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    if demos is None:
        demos = EnvironmentSpec("planning").make().demos()
    demos = as_trajectory_batch(demos)
    label = type(encoder).__name__
    # Trajectories to encode: the demos, reversed and cut, so codes vary.
    queries = TrajectoryBatch.from_list(
        [d for d in demos]
        + [d[::-1] for d in demos]
        + [d[: max(2, len(d) // 3)] for d in demos]
    )

    fits: list[Encoder] = []

    def fitted() -> Encoder:
        """A fresh fit (for the checks that compare fits)."""
        return clone(encoder).fit(demos)

    def shared() -> Encoder:
        """One fit, made once, for the checks that only encode with it."""
        if not fits:
            fits.append(fitted())
        return fits[0]

    def not_fitted_error() -> None:
        try:
            clone(encoder).encode(queries)
        except NotFittedError:
            return
        except Exception as error:
            raise ConformanceError(
                f"encode before fit raised {type(error).__name__}, not "
                "sklearn.exceptions.NotFittedError (use check_is_fitted)."
            ) from None
        raise ConformanceError("encode before fit did not raise NotFittedError.")

    def fit_returns_self() -> None:
        fresh = clone(encoder)
        _require(fresh.fit(demos) is fresh, "fit must return self.")

    def code_shapes() -> None:
        enc = shared()
        codes, likelihood = enc.encode_and_score(queries)
        dim = enc.measure_space.dim
        _require(
            np.shape(codes) == (len(queries), dim),
            f"codes have shape {np.shape(codes)}; expected (n, measure_space.dim) = "
            f"({len(queries)}, {dim}).",
        )
        _require(
            np.shape(likelihood) == (len(queries),)
            and bool(np.all(np.isfinite(likelihood))),
            "log_likelihood must be a finite (n,) array.",
        )

    def codes_in_space() -> None:
        enc = shared()
        space: MeasureSpace = enc.measure_space
        codes = np.asarray(enc.encode(queries))
        inside = np.all((codes >= space.low) & (codes <= space.high))
        _require(bool(inside), "codes lie outside measure_space's [low, high].")
        if space.discrete:
            _require(
                bool(np.all(codes == np.round(codes))),
                "measure_space says discrete, but codes are not integers.",
            )

    def deterministic() -> None:
        a, b = fitted(), fitted()
        _require(
            np.array_equal(a.encode(queries), b.encode(queries)),
            "two fits on the same demonstrations gave different codes; seed "
            "everything random (a random_state parameter).",
        )

    def batch_split_invariance() -> None:
        enc = shared()
        half = len(queries) // 2
        whole = np.asarray(enc.encode(queries))
        parts = np.concatenate(
            [
                enc.encode(TrajectoryBatch.from_list(list(queries)[:half])),
                enc.encode(TrajectoryBatch.from_list(list(queries)[half:])),
            ]
        )
        _require(
            np.array_equal(whole, parts),
            "encoding a batch whole and in two halves gave different codes.",
        )

    def save_load_round_trip() -> None:
        enc = shared()
        registry = name or f"lfbd-testing-{label}"
        registered = name is None and registry not in plugins.available("encoders")
        if registered:
            plugins.register("encoders", registry, type(enc))
        try:
            with tempfile.TemporaryDirectory() as folder:
                try:
                    save_encoder(enc, registry, folder)
                except TypeError as error:
                    raise ConformanceError(
                        f"cannot be saved without pickle: {error}"
                    ) from None
                back = load_encoder(folder)
        finally:
            if registered:
                plugins.unregister("encoders", registry)
        _require(
            np.array_equal(back.encode(queries), enc.encode(queries)),
            "the encoder loaded back gives other codes: get_state/set_state must "
            "restore everything fit learned.",
        )

    def distances() -> None:
        enc = shared()
        codes = np.asarray(enc.encode(queries))
        same = np.asarray(enc.distance(codes, codes))
        _require(same.shape == (len(codes),), "distance must broadcast to (n,).")
        _require(bool(np.allclose(same, 0.0)), "distance(z, z) must be 0.")
        other = np.asarray(enc.distance(codes, codes[::-1]))
        _require(bool(np.all(other >= 0)), "distances must be non-negative.")

    def rejects_wrong_dimension() -> None:
        enc = shared()
        wrong = [np.zeros((5, demos.state_dim + 1))]
        try:
            enc.encode(wrong)
        except ValueError:
            return
        raise ConformanceError(
            "encode accepted states of another dimension; raise ValueError "
            "(Encoder._as_batch does it)."
        )

    return [
        Check(label, "not_fitted_error", not_fitted_error),
        Check(label, "fit_returns_self", fit_returns_self),
        Check(label, "code_shapes", code_shapes),
        Check(label, "codes_inside_measure_space", codes_in_space),
        Check(label, "deterministic", deterministic),
        Check(label, "batch_split_invariance", batch_split_invariance),
        Check(label, "save_load_round_trip", save_load_round_trip),
        Check(label, "distances", distances),
        Check(label, "rejects_wrong_dimension", rejects_wrong_dimension),
    ]


def check_encoder(encoder: Encoder, demos: Any = None, **kwargs) -> None:
    """Runs [`encoder_checks()`][lfbd.testing.encoder_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    _run_all(encoder_checks(encoder, demos, **kwargs))


# -- archives ------------------------------------------------------------------------

_SPACE = MeasureSpace(low=np.zeros(2), high=np.full(2, 9.0), discrete=True, n_codes=100)
_FIELDS: dict[str, Any] = {
    "valid": ((), np.bool_),
    "log_likelihood": ((), np.float64),
}


def archive_factory_checks(
    factory: Callable[..., Any], *, label: str | None = None
) -> list[Check]:
    """The checks of an archive factory, called as lfbd calls it (2-D discrete codes
    in ``[0, 9]``, 3 parameters, the ``valid`` and ``log_likelihood`` fields)."""
    from ribs.archives import ArchiveBase

    label = str(label or getattr(factory, "__name__", type(factory).__name__))

    def make():
        return factory(
            solution_dim=3,
            measure_space=_SPACE,
            extra_fields=_FIELDS,
            qd_score_offset=0.0,
            seed=0,
        )

    def batch(codes, objective):
        n = len(codes)
        return {
            "solution": np.zeros((n, 3)),
            "objective": np.asarray(objective, dtype=np.float64),
            "measures": np.asarray(codes, dtype=np.float64),
            "valid": np.ones(n, bool),
            "log_likelihood": np.zeros(n),
        }

    def is_ribs_archive() -> None:
        _require(isinstance(make(), ArchiveBase), "must return a ribs ArchiveBase.")

    def add_and_retrieve() -> None:
        archive = make()
        archive.add(**batch([[1, 1], [2, 2], [1, 1]], [1.0, 2.0, 3.0]))
        occupied, data = archive.retrieve([[1, 1], [2, 2]])
        _require(bool(np.all(occupied)), "added elites are not retrieved.")
        _require(
            data["objective"].tolist() == [3.0, 2.0],
            "each cell must keep its best elite.",
        )

    def failed_add_changes_nothing() -> None:
        archive = make()
        archive.add(**batch([[1, 1]], [1.0]))
        before = len(archive)
        broken = batch([[4, 4], [5, 5]], [1.0, 2.0])
        del broken["valid"]
        with contextlib.suppress(Exception):  # whatever the archive raises
            archive.add(**broken)
        _require(len(archive) == before, "a failed add must not add elites.")
        occupied, _ = archive.retrieve([[4, 4], [5, 5]])
        _require(not np.any(occupied), "a failed add must leave no elite behind.")

    def clear_during_iteration() -> None:
        archive = make()
        archive.add(**batch([[1, 1], [2, 2]], [1.0, 2.0]))
        try:
            for _ in archive:
                archive.clear()
        except RuntimeError:
            return
        raise ConformanceError(
            "clear() during an iteration over the archive must raise RuntimeError, "
            "as ribs' archives do."
        )

    def index_of_single() -> None:
        archive = make()
        archive.add(**batch([[3, 4]], [1.0]))
        _require(
            int(archive.index_of_single([3, 4])) == int(archive.index_of([[3, 4]])[0]),
            "index_of_single must agree with index_of.",
        )

    return [
        Check(label, "is_ribs_archive", is_ribs_archive),
        Check(label, "add_and_retrieve", add_and_retrieve),
        Check(label, "failed_add_changes_nothing", failed_add_changes_nothing),
        Check(label, "clear_during_iteration_raises", clear_during_iteration),
        Check(label, "index_of_single", index_of_single),
    ]


def check_archive_factory(factory: Callable[..., Any], **kwargs) -> None:
    """Runs [`archive_factory_checks()`][lfbd.testing.archive_factory_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    _run_all(archive_factory_checks(factory, **kwargs))


# -- emitters, evaluators, callbacks ---------------------------------------------------


def emitter_factory_checks(
    factory: Callable[..., Any], *, label: str | None = None
) -> list[Check]:
    """The checks of an emitter factory: ``ask`` returns ``(batch_size, param_dim)``
    solutions within the bounds once the archive holds elites."""
    from lfbd.archives import hashed

    label = str(label or getattr(factory, "__name__", type(factory).__name__))

    def ask_within_bounds() -> None:
        archive = hashed(
            solution_dim=3, measure_space=_SPACE, extra_fields=_FIELDS, seed=0
        )
        archive.add(
            np.full((2, 3), 0.5),
            [1.0, 2.0],
            [[1, 1], [2, 2]],
            valid=[True, True],
            log_likelihood=[0.0, 0.0],
        )
        bounds = np.array([[0.0, 1.0]] * 3)
        emitter = factory(archive, bounds=bounds, batch_size=8, seed=0)
        asked = np.asarray(emitter.ask())
        _require(
            asked.shape == (8, 3), f"ask returned shape {asked.shape}, not (8, 3)."
        )
        _require(
            bool(np.all((asked >= 0.0) & (asked <= 1.0))),
            "ask returned solutions outside the bounds it was given.",
        )

    return [Check(label, "ask_within_bounds", ask_within_bounds)]


def check_emitter_factory(factory: Callable[..., Any], **kwargs) -> None:
    """Runs [`emitter_factory_checks()`][lfbd.testing.emitter_factory_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    _run_all(emitter_factory_checks(factory, **kwargs))


def evaluator_checks(
    factory: Callable[..., Any], *, spec: EnvironmentSpec | None = None, **kwargs
) -> list[Check]:
    """The checks of an evaluator class: its rollouts equal the environment's own,
    in order, and ``close`` may be called twice."""
    spec = spec or EnvironmentSpec("planning")
    label = str(getattr(factory, "__name__", type(factory).__name__))

    def same_as_environment() -> None:
        env = spec.make()
        bounds = np.asarray(env.param_bounds)
        params = np.random.default_rng(0).uniform(
            bounds[:, 0], bounds[:, 1], size=(40, env.param_dim)
        )
        seeds = rollout_seeds(0, 0, 40)
        evaluator = factory(spec, **kwargs)
        try:
            got = evaluator.evaluate(params, seeds)
        finally:
            evaluator.close()
            evaluator.close()
        _require(
            _same_rollouts(got, env.evaluate(params, seeds)),
            "the rollouts differ from the environment's own (order, seeds?).",
        )

    return [Check(label, "same_as_environment", same_as_environment)]


def check_evaluator(factory: Callable[..., Any], **kwargs) -> None:
    """Runs [`evaluator_checks()`][lfbd.testing.evaluator_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    _run_all(evaluator_checks(factory, **kwargs))


def callback_checks(
    callback_factory: Callable[[], Any], *, label: str | None = None
) -> list[Check]:
    """The checks of a callback: built by ``callback_factory()``, it survives a small
    real run (its hooks called with the run and each record)."""
    label = str(label or getattr(callback_factory, "__name__", "callback"))

    def hooks_in_a_run() -> None:
        from lfbd.callbacks import Callback

        callback = callback_factory()
        _require(isinstance(callback, Callback), "must be an lfbd.callbacks.Callback.")
        name = "lfbd-testing-callback"
        plugins.register("callbacks", name, lambda: callback, overwrite=True)
        try:
            from lfbd.runner import run

            run(
                "planning-lower",
                overrides=[
                    "evaluations=1000",
                    "initial_samples=500",
                    "batch_size=500",
                    f"callbacks=[{{name: {name}}}]",
                    "analysis=false",
                ],
                save=False,
                progress=False,
            )
        finally:
            plugins.unregister("callbacks", name)

    return [Check(label, "hooks_in_a_run", hooks_in_a_run)]


def check_callback(callback_factory: Callable[[], Any], **kwargs) -> None:
    """Runs [`callback_checks()`][lfbd.testing.callback_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    _run_all(callback_checks(callback_factory, **kwargs))


# -- pytest ------------------------------------------------------------------------


def parametrize_with_checks(check_lists: Sequence[list[Check]]):
    """A ``pytest.mark.parametrize("check", ...)`` over every check of the given
    lists (from the ``*_checks`` functions), with readable ids."""
    import pytest

    checks = [check for group in check_lists for check in group]
    return pytest.mark.parametrize("check", checks, ids=[c.id for c in checks])
