"""The conformance checks of an encoder, one ``check_<promise>`` function each.

Each takes an [`EncoderCase`][lfbd.testing.encoders.EncoderCase] (the unfitted
encoder, the demonstrations to fit it on, trajectories to encode) and raises
[`ConformanceError`][lfbd.testing.ConformanceError] when the promise is broken.
[`encoder_checks()`][lfbd.testing.encoder_checks] lists them for one encoder.
"""

from __future__ import annotations

import functools
import tempfile
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfbd.encoders import Encoder
from lfbd.envs import EnvironmentSpec
from lfbd.measure_space import MeasureSpace
from lfbd.registry import _plugins as plugins
from lfbd.store._encoder_files import load_encoder, save_encoder
from lfbd.testing._base import Check, ConformanceError, bind, require, run_all
from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch


@dataclass
class EncoderCase:
    """An encoder under test.

    Attributes:
        encoder: The unfitted encoder (cloned for every fit).
        demos: The demonstrations it is fitted on.
        name: Its registry name for the save/load round trip, or None (then it is
            registered under a temporary name for that check).
    """

    encoder: Encoder
    demos: TrajectoryBatch
    name: str | None = None

    @property
    def label(self) -> str:
        return type(self.encoder).__name__

    @functools.cached_property
    def queries(self) -> TrajectoryBatch:
        """Trajectories to encode: the demos, reversed and cut, so codes vary."""
        demos = list(self.demos)
        return TrajectoryBatch.from_list(
            demos + [d[::-1] for d in demos] + [d[: max(2, len(d) // 3)] for d in demos]
        )

    def fresh(self) -> Encoder:
        """An unfitted clone."""
        from sklearn.base import clone

        return clone(self.encoder)

    def fit(self) -> Encoder:
        """A fresh fit (for the checks that compare fits); the fitted clone even when
        ``fit`` forgets to return it (`check_fit_returns_self` says so)."""
        encoder = self.fresh()
        encoder.fit(self.demos)
        return encoder

    @functools.cached_property
    def fitted(self) -> Encoder:
        """One fit, made once, for the checks that only encode with it."""
        return self.fit()


def check_not_fitted_error(case: EncoderCase) -> None:
    from sklearn.exceptions import NotFittedError

    try:
        case.fresh().encode(case.queries)
    except NotFittedError:
        return
    except Exception as error:
        raise ConformanceError(
            f"encode before fit raised {type(error).__name__}, not "
            "sklearn.exceptions.NotFittedError (use check_is_fitted)."
        ) from None
    raise ConformanceError("encode before fit did not raise NotFittedError.")


def check_fit_returns_self(case: EncoderCase) -> None:
    fresh = case.fresh()
    require(fresh.fit(case.demos) is fresh, "fit must return self.")


def check_code_shapes(case: EncoderCase) -> None:
    encoder, queries = case.fitted, case.queries
    codes, likelihood = encoder.encode_and_score(queries)
    dim = encoder.measure_space.dim
    require(
        np.shape(codes) == (len(queries), dim),
        f"codes have shape {np.shape(codes)}; expected (n, measure_space.dim) = "
        f"({len(queries)}, {dim}).",
    )
    require(
        np.shape(likelihood) == (len(queries),)
        and bool(np.all(np.isfinite(likelihood))),
        "log_likelihood must be a finite (n,) array.",
    )


def check_codes_inside_measure_space(case: EncoderCase) -> None:
    space: MeasureSpace = case.fitted.measure_space
    codes = np.asarray(case.fitted.encode(case.queries))
    inside = np.all((codes >= space.low) & (codes <= space.high))
    require(bool(inside), "codes lie outside measure_space's [low, high].")
    if space.discrete:
        require(
            bool(np.all(codes == np.round(codes))),
            "measure_space says discrete, but codes are not integers.",
        )


def check_deterministic(case: EncoderCase) -> None:
    a, b = case.fit(), case.fit()
    require(
        np.array_equal(a.encode(case.queries), b.encode(case.queries)),
        "two fits on the same demonstrations gave different codes; seed "
        "everything random (a random_state parameter).",
    )


def check_batch_split_invariance(case: EncoderCase) -> None:
    encoder, queries = case.fitted, list(case.queries)
    half = len(queries) // 2
    parts = np.concatenate(
        [
            encoder.encode(TrajectoryBatch.from_list(queries[:half])),
            encoder.encode(TrajectoryBatch.from_list(queries[half:])),
        ]
    )
    require(
        np.array_equal(np.asarray(encoder.encode(case.queries)), parts),
        "encoding a batch whole and in two halves gave different codes.",
    )


def check_save_load_round_trip(case: EncoderCase) -> None:
    encoder = case.fitted
    registry = case.name or f"lfbd-testing-{case.label}"
    registered = case.name is None and registry not in plugins.available("encoders")
    if registered:
        plugins.register("encoders", registry, type(encoder))
    try:
        with tempfile.TemporaryDirectory() as folder:
            try:
                save_encoder(encoder, registry, folder)
            except TypeError as error:
                raise ConformanceError(
                    f"cannot be saved without pickle: {error}"
                ) from None
            back = load_encoder(folder)
    finally:
        if registered:
            plugins.unregister("encoders", registry)
    require(
        np.array_equal(back.encode(case.queries), encoder.encode(case.queries)),
        "the encoder loaded back gives other codes: get_state/set_state must "
        "restore everything fit learned.",
    )


def check_distances(case: EncoderCase) -> None:
    encoder = case.fitted
    codes = np.asarray(encoder.encode(case.queries))
    same = np.asarray(encoder.distance(codes, codes))
    require(same.shape == (len(codes),), "distance must broadcast to (n,).")
    require(bool(np.allclose(same, 0.0)), "distance(z, z) must be 0.")
    other = np.asarray(encoder.distance(codes, codes[::-1]))
    require(bool(np.all(other >= 0)), "distances must be non-negative.")


def check_rejects_wrong_dimension(case: EncoderCase) -> None:
    wrong = [np.zeros((5, case.demos.state_dim + 1))]
    try:
        case.fitted.encode(wrong)
    except ValueError:
        return
    raise ConformanceError(
        "encode accepted states of another dimension; raise ValueError "
        "(lfbd.trajectories.check_trajectories does it)."
    )


_CHECKS = (
    check_not_fitted_error,
    check_fit_returns_self,
    check_code_shapes,
    check_codes_inside_measure_space,
    check_deterministic,
    check_batch_split_invariance,
    check_save_load_round_trip,
    check_distances,
    check_rejects_wrong_dimension,
)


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
    if demos is None:
        demos = EnvironmentSpec("planning").make().demos()
    case = EncoderCase(encoder, as_trajectory_batch(demos), name)
    return bind(case.label, _CHECKS, case)


def check_encoder(encoder: Encoder, demos: Any = None, **kwargs) -> None:
    """Runs [`encoder_checks()`][lfbd.testing.encoder_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    run_all(encoder_checks(encoder, demos, **kwargs))
