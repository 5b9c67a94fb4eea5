"""The conformance check of an evaluator: the environment's own rollouts, in order.

[`evaluator_checks()`][lfbd.testing.evaluator_checks] lists it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from lfbd.envs import EnvironmentSpec
from lfbd.testing._base import Check, require, run_all, same_rollouts
from lfbd.utils._seeding import rollout_seeds


def check_same_as_environment(
    factory: Callable[..., Any], spec: EnvironmentSpec, kwargs: dict[str, Any]
) -> None:
    """``factory(spec, **kwargs)`` rolls out 40 parameters as the environment does,
    in order, and ``close`` may be called twice."""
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
    require(
        same_rollouts(got, env.evaluate(params, seeds)),
        "the rollouts differ from the environment's own (order, seeds?).",
    )


def evaluator_checks(
    factory: Callable[..., Any], *, spec: EnvironmentSpec | None = None, **kwargs: Any
) -> list[Check]:
    """The checks of an evaluator class: its rollouts equal the environment's own,
    in order, and ``close`` may be called twice.

    Args:
        factory: The evaluator class (or a factory called like one).
        spec: The environment to roll out (default: ``planning``).
        **kwargs: Passed to ``factory``.
    """
    run = functools.partial(
        check_same_as_environment, factory, spec or EnvironmentSpec("planning"), kwargs
    )
    label = str(getattr(factory, "__name__", type(factory).__name__))
    return [Check(label, "same_as_environment", run)]


def check_evaluator(factory: Callable[..., Any], **kwargs) -> None:
    """Runs [`evaluator_checks()`][lfbd.testing.evaluator_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    run_all(evaluator_checks(factory, **kwargs))
