"""The conformance checks of an environment, one ``check_<promise>`` function each.

Each takes an [`EnvironmentCase`][lfbd.testing.environments.EnvironmentCase] (the
environment, its spec when it has one, a batch of parameters and their seeds) and raises
[`ConformanceError`][lfbd.testing.ConformanceError] when the promise is broken.
[`environment_checks()`][lfbd.testing.environment_checks] lists them for one
environment.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import yaml

from lfbd.envs import (
    Environment,
    EnvironmentSpec,
    NoDemonstrationsError,
    Rollouts,
    Transitions,
)
from lfbd.testing._base import (
    Check,
    ConformanceError,
    bind,
    require,
    run_all,
    same_rollouts,
)
from lfbd.trajectories import as_trajectory_batch
from lfbd.utils._seeding import rollout_seeds


@dataclass
class EnvironmentCase:
    """An environment under test.

    Attributes:
        environment: The environment.
        spec: Its spec, when it was given as a name or a spec (then it is also
            rebuilt from the spec), else None.
        n: How many rollouts a batch holds.
        seed: Seeds the parameters and the rollouts.
    """

    environment: Environment
    spec: EnvironmentSpec | None
    n: int = 24
    seed: int = 0

    @classmethod
    def of(
        cls, environment: Environment | EnvironmentSpec | str, *, n: int, seed: int
    ) -> EnvironmentCase:
        """The case of a registry name, a spec or an instance."""
        spec = (
            EnvironmentSpec(environment)
            if isinstance(environment, str)
            else environment
            if isinstance(environment, EnvironmentSpec)
            else None
        )
        built = spec.make() if spec is not None else environment
        return cls(built, spec, n, seed)  # type: ignore[arg-type]

    @property
    def label(self) -> str:
        return (
            self.spec.name if self.spec is not None else type(self.environment).__name__
        )

    @functools.cached_property
    def params(self) -> np.ndarray:
        """``(n, param_dim)`` parameters within the bounds, drawn once."""
        env = self.environment
        bounds = np.asarray(env.param_bounds, dtype=np.float64)
        rng = np.random.default_rng(self.seed)
        return rng.uniform(bounds[:, 0], bounds[:, 1], size=(self.n, env.param_dim))

    @functools.cached_property
    def seeds(self) -> np.ndarray:
        """``(n,)`` rollout seeds of ``params``."""
        return rollout_seeds(self.seed, 0, self.n)

    def rollouts(self) -> Rollouts:
        return self.environment.evaluate(self.params, self.seeds)


def check_param_bounds_shape(case: EnvironmentCase) -> None:
    env = case.environment
    bounds = np.asarray(env.param_bounds, dtype=np.float64)
    require(
        bounds.shape == (env.param_dim, 2),
        f"param_bounds has shape {bounds.shape}; it must be (param_dim, 2) = "
        f"({env.param_dim}, 2): one (low, high) row per parameter.",
    )
    require(bool(np.all(bounds[:, 0] < bounds[:, 1])), "every low must be < high.")


def check_rollout_shapes_and_dtypes(case: EnvironmentCase) -> None:
    n, out = case.n, case.rollouts()
    require(isinstance(out, Rollouts), "evaluate must return lfbd.envs.Rollouts.")
    require(len(out) == n, f"evaluate returned {len(out)} rollouts for {n}.")
    require(
        out.reward.shape == (n,) and out.reward.dtype.kind == "f",
        f"reward must be a float (n,) array, got {out.reward.dtype} "
        f"{out.reward.shape}.",
    )
    require(bool(np.all(np.isfinite(out.reward))), "rewards must be finite.")
    require(
        out.valid.shape == (n,) and out.valid.dtype == np.bool_,
        f"valid must be a bool (n,) array, got {out.valid.dtype} {out.valid.shape}.",
    )
    state_dim = case.environment.state_dim
    require(
        out.states.state_dim == state_dim,
        f"states have dimension {out.states.state_dim}, state_dim says {state_dim}.",
    )
    require(bool(np.all(out.states.lengths >= 1)), "every rollout needs a state.")


def check_deterministic_under_seeds(case: EnvironmentCase) -> None:
    require(
        same_rollouts(case.rollouts(), case.rollouts()),
        "the same parameters and seeds gave different rollouts; draw every "
        "random number from the seeds evaluate() receives.",
    )


def check_batch_split_invariance(case: EnvironmentCase) -> None:
    env, params, seeds, half = case.environment, case.params, case.seeds, case.n // 2
    parts = Rollouts.concatenate(
        [
            env.evaluate(params[:half], seeds[:half]),
            env.evaluate(params[half:], seeds[half:]),
        ]
    )
    require(
        same_rollouts(case.rollouts(), parts),
        "evaluating the batch whole and in two halves gave different rollouts; "
        "a rollout may depend on its own parameters and seed only.",
    )


def check_demonstrations(case: EnvironmentCase) -> None:
    env = case.environment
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
    require(len(demonstrations) > 0, "demos() returned no demonstration.")
    require(
        demonstrations.state_dim == env.state_dim,
        f"demonstrations have dimension {demonstrations.state_dim}, state_dim "
        f"says {env.state_dim}.",
    )


def check_rejects_bad_params(case: EnvironmentCase) -> None:
    env = case.environment
    try:
        env.evaluate(np.zeros((2, env.param_dim + 1)), rollout_seeds(case.seed, 0, 2))
    except ValueError:
        return
    raise ConformanceError(
        "evaluate accepted parameters of the wrong dimension; raise ValueError "
        "(Environment.check_params does it)."
    )


def check_rebuild_from_spec(case: EnvironmentCase) -> None:
    """An environment rebuilt from its spec's YAML (as a Ray worker rebuilds it)
    rolls out the same; only for cases with a spec."""
    spec = case.spec
    assert spec is not None
    try:
        text = yaml.safe_dump(dict(spec.kwargs))
    except yaml.YAMLError as error:
        raise ConformanceError(
            f"the spec's keyword arguments are not plain YAML data ({error}); "
            "Ray workers rebuild the environment from name + kwargs."
        ) from None
    require(
        yaml.safe_load(text) == dict(spec.kwargs) or not spec.kwargs,
        "the spec's keyword arguments must survive YAML (Ray workers rebuild "
        "the environment from name + kwargs).",
    )
    again = EnvironmentSpec(spec.name, yaml.safe_load(text) or {}).make()
    require(
        same_rollouts(case.rollouts(), again.evaluate(case.params, case.seeds)),
        "an environment rebuilt from its spec rolls out differently.",
    )


def check_transitions_match_rollouts(case: EnvironmentCase) -> None:
    """An environment that records steps (``transitions`` gives a
    [`Transitions`][lfbd.envs.Transitions]) records the episodes ``evaluate``
    runs: one step fewer than states, rewards that sum to the episode's."""
    steps = case.environment.transitions(case.params, case.seeds)
    if steps is None:
        return  # records no steps: the default
    require(
        isinstance(steps, Transitions),
        "transitions must return lfbd.envs.Transitions or None.",
    )
    out = case.rollouts()
    require(
        np.array_equal(steps.actions.lengths + 1, out.states.lengths),
        "transitions must record one action per step of evaluate's episodes (one "
        "fewer than its states).",
    )
    totals = np.array([rewards.sum() for rewards in steps.rewards])
    require(
        bool(np.allclose(totals, out.reward, rtol=1e-6, atol=1e-6)),
        "the per-step rewards of transitions must sum to evaluate's rewards.",
    )


_CHECKS = (
    check_param_bounds_shape,
    check_rollout_shapes_and_dtypes,
    check_deterministic_under_seeds,
    check_batch_split_invariance,
    check_demonstrations,
    check_rejects_bad_params,
    check_transitions_match_rollouts,
)


def environment_checks(
    environment: Environment | EnvironmentSpec | str, *, n: int = 24, seed: int = 0
) -> list[Check]:
    """The checks of an environment: a registry name, an
    [`EnvironmentSpec`][lfbd.envs.EnvironmentSpec]
    (both also checked for a rebuild from the spec) or an instance.

    Args:
        environment: What to check.
        n: Rollouts per batch.
        seed: Seeds the parameters and the rollouts.
    """
    case = EnvironmentCase.of(environment, n=n, seed=seed)
    checks = _CHECKS + ((check_rebuild_from_spec,) if case.spec is not None else ())
    return bind(case.label, checks, case)


def check_environment(environment, **kwargs) -> None:
    """Runs [`environment_checks()`][lfbd.testing.environment_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    run_all(environment_checks(environment, **kwargs))
