"""lfbd.testing: every built-in passes its conformance checks, and each check fails
on a plugin that breaks exactly its promise."""

from __future__ import annotations

import numpy as np
import pytest

from lfbd import testing
from lfbd.callbacks import MetricsCSV, ProgressBar
from lfbd.encoders import GMMFrequencyEncoder, GMMTopMEncoder, GMMTopMLikelihoodEncoder
from lfbd.envs import EnvironmentSpec, PlanningEnvironment, Rollouts, Transitions
from lfbd.evaluators import LocalEvaluator
from lfbd.registry import _plugins as plugins
from lfbd.trajectories import TrajectoryBatch

BUILT_INS = [
    testing.environment_checks("planning"),
    testing.environment_checks("planning-second-obstacle"),
    testing.environment_checks(
        EnvironmentSpec(
            "gymnasium", {"id": "MountainCarContinuous-v0", "max_steps": 40}
        )
    ),
    testing.environment_checks(
        EnvironmentSpec(
            "gymnasium", {"id": "CartPole-v1", "policy": {"name": "linear"}}
        )
    ),
    testing.encoder_checks(GMMTopMEncoder(n_components=6, m=3), name="gmm-topm"),
    testing.encoder_checks(
        GMMTopMLikelihoodEncoder(n_components=6, m=3), name="gmm-topm-likelihood"
    ),
    testing.encoder_checks(GMMFrequencyEncoder(n_components=5), name="gmm-frequency"),
    testing.encoder_checks(
        GMMTopMLikelihoodEncoder(n_components=6, m=3, standardize=True),
        name="gmm-topm-likelihood",
    ),
    *(
        testing.archive_factory_checks(plugins.load("archives", name), label=name)
        for name in ("hashed", "grid")
    ),
    *(
        testing.emitter_factory_checks(plugins.load("emitters", name), label=name)
        for name in ("gaussian", "iso-line", "cma-me")
    ),
    testing.evaluator_checks(LocalEvaluator),
    testing.callback_checks(MetricsCSV),
    testing.callback_checks(lambda: ProgressBar(leave=False), label="progress"),
]


@testing.parametrize_with_checks(BUILT_INS)
def test_built_ins_conform(check):
    check()


def test_the_example_plugin_conforms():
    from lfbd_kmeans import KMeansTopMEncoder

    testing.check_encoder(KMeansTopMEncoder(n_clusters=8, m=3), name="kmeans-topm")


# -- one broken plugin per check ----------------------------------------------------


class BadBounds(PlanningEnvironment):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.param_bounds = np.zeros((2, self.param_dim))  # (2, d), not (d, 2)


class BadShapes(PlanningEnvironment):
    def evaluate(self, params, seeds=None):  # drops the last rollout
        out = super().evaluate(params, seeds)
        states = TrajectoryBatch.from_list(list(out.states)[:-1])
        return Rollouts(states, out.reward[:-1], out.valid[:-1], out.info)


class Noisy(PlanningEnvironment):
    def evaluate(self, params, seeds=None):
        out = super().evaluate(params, seeds)
        noise = np.random.default_rng().normal(size=len(out.reward))
        return Rollouts(out.states, out.reward + noise, out.valid, out.info)


class BatchDependent(PlanningEnvironment):
    def evaluate(self, params, seeds=None):
        out = super().evaluate(params, seeds)
        return Rollouts(out.states, out.reward + len(params), out.valid, out.info)


class NoDemos(PlanningEnvironment):
    def demos(self):
        return TrajectoryBatch.from_list([])


class DemosNotImplemented(PlanningEnvironment):
    def demos(self):
        raise NotImplementedError


class AcceptsAnything(PlanningEnvironment):
    def check_params(self, params):
        return np.asarray(params, dtype=np.float64)[:, : self.param_dim]


class StepsOfAnotherEpisode(PlanningEnvironment):
    def transitions(self, params, seeds=None):  # rewards doubled
        steps = super().transitions(params, seeds)
        doubled = TrajectoryBatch(2 * steps.rewards.states, steps.rewards.offsets)
        return Transitions(steps.observations, steps.actions, doubled, steps.terminated)


ENVIRONMENT_BREAKS = [
    (BadBounds, "param_bounds_shape", "param_bounds has shape"),
    (BadShapes, "rollout_shapes_and_dtypes", "rollouts for"),
    (Noisy, "deterministic_under_seeds", "gave different rollouts"),
    (BatchDependent, "batch_split_invariance", "whole and in two halves"),
    (NoDemos, "demonstrations", "no demonstration"),
    (DemosNotImplemented, "demonstrations", "keeps the default demos"),
    (AcceptsAnything, "rejects_bad_params", "wrong dimension"),
    (StepsOfAnotherEpisode, "transitions_match_rollouts", "must sum to evaluate's"),
]


@pytest.mark.parametrize(("cls", "name", "message"), ENVIRONMENT_BREAKS)
def test_each_environment_check_catches_its_break(cls, name, message):
    checks = {c.name: c for c in testing.environment_checks(cls())}
    with pytest.raises(testing.ConformanceError, match=message):
        checks[name]()


class Tagged(PlanningEnvironment):
    """Planning with one extra keyword argument of any type."""

    def __init__(self, *, tag=None, **kwargs):
        super().__init__(**kwargs)
        self.tag = tag


def test_rebuild_from_spec_catches_unserialisable_kwargs():
    plugins.register("environments", "lfbd-test-tagged", Tagged)
    try:
        fine = EnvironmentSpec("lfbd-test-tagged", {"tag": [1, 2]})
        {c.name: c for c in testing.environment_checks(fine)}["rebuild_from_spec"]()
        broken = EnvironmentSpec("lfbd-test-tagged", {"tag": object()})
        checks = {c.name: c for c in testing.environment_checks(broken)}
        with pytest.raises(testing.ConformanceError, match="not plain YAML data"):
            checks["rebuild_from_spec"]()
    finally:
        plugins.unregister("environments", "lfbd-test-tagged")


class EagerEncoder(GMMTopMEncoder):
    """Encodes before fit (no NotFittedError)."""

    def encode_and_score(self, trajectories):
        if not hasattr(self, "gmm_"):
            n = len(TrajectoryBatch.from_list(list(trajectories)))
            return np.zeros((n, self.m)), np.zeros(n)
        return super().encode_and_score(trajectories)


class FitReturnsNone(GMMTopMEncoder):
    def fit(self, demos):
        super().fit(demos)


class WrongShape(GMMTopMEncoder):
    def encode_and_score(self, trajectories):
        codes, likelihood = super().encode_and_score(trajectories)
        return codes[:, :-1], likelihood


class OutOfSpace(GMMTopMEncoder):
    def encode_and_score(self, trajectories):
        codes, likelihood = super().encode_and_score(trajectories)
        return codes + 100, likelihood


class Unseeded(GMMTopMEncoder):
    def fit(self, demos):
        self.random_state = int(np.random.default_rng().integers(1 << 30))
        return super().fit(demos)


class BatchSensitive(GMMTopMEncoder):
    def encode_and_score(self, trajectories):
        codes, likelihood = super().encode_and_score(trajectories)
        return codes * 0 + len(codes), likelihood


class ForgetsOnLoad(GMMTopMEncoder):
    def set_state(self, meta, arrays):
        super().set_state(meta, arrays)
        self._constant = self._constant + 1e3  # the loaded one scores otherwise
        self._projected_means = self._projected_means[::-1].copy()
        return self


class BadDistance(GMMTopMEncoder):
    def distance(self, z_a, z_b):
        return np.ones(np.broadcast_shapes(np.shape(z_a), np.shape(z_b))[:-1])


class AnyDimension(GMMTopMEncoder):
    def encode_and_score(self, trajectories):
        batch = TrajectoryBatch.from_list([np.asarray(t)[:, :2] for t in trajectories])
        return super().encode_and_score(batch)


ENCODER_BREAKS = [
    (EagerEncoder, "not_fitted_error", "did not raise NotFittedError"),
    (FitReturnsNone, "fit_returns_self", "fit must return self"),
    (WrongShape, "code_shapes", "codes have shape"),
    (OutOfSpace, "codes_inside_measure_space", "outside measure_space"),
    (Unseeded, "deterministic", "different codes"),
    (BatchSensitive, "batch_split_invariance", "whole and in two halves"),
    (ForgetsOnLoad, "save_load_round_trip", "loaded back gives other codes"),
    (BadDistance, "distances", "distance\\(z, z\\) must be 0"),
    (AnyDimension, "rejects_wrong_dimension", "another dimension"),
]


@pytest.mark.parametrize(("cls", "name", "message"), ENCODER_BREAKS)
def test_each_encoder_check_catches_its_break(cls, name, message):
    checks = {c.name: c for c in testing.encoder_checks(cls(n_components=6, m=3))}
    with pytest.raises(testing.ConformanceError, match=message):
        checks[name]()


def _hashed(**kwargs):
    return plugins.load("archives", "hashed")(**kwargs)


def not_an_archive(**kwargs):
    return object()


def keeps_the_worst(**kwargs):
    archive = _hashed(**kwargs)
    original = archive.add

    def add(solution, objective, measures, **fields):
        return original(solution, -np.asarray(objective), measures, **fields)

    archive.add = add
    return archive


def half_adds_on_failure(**kwargs):
    archive = _hashed(**kwargs)
    original = archive.add

    def add(solution, objective, measures, **fields):
        if "valid" not in fields:  # adds what it can, then fails
            fields["valid"] = np.ones(len(objective), bool)
            original(solution, objective, measures, **fields)
            raise ValueError("missing field")
        return original(solution, objective, measures, **fields)

    archive.add = add
    return archive


def clear_ignores_iteration(**kwargs):
    archive = _hashed(**kwargs)
    from ribs.archives import ArrayStore

    def clear():
        archive._store = ArrayStore(field_desc=archive._store.field_desc, capacity=8)
        archive._keys = type(archive._keys).empty()

    archive.clear = clear
    return archive


def inconsistent_index(**kwargs):
    archive = _hashed(**kwargs)
    archive.index_of_single = lambda measures: 12345
    return archive


ARCHIVE_BREAKS = [
    (not_an_archive, "is_ribs_archive", "ribs ArchiveBase"),
    (keeps_the_worst, "add_and_retrieve", "best elite"),
    (half_adds_on_failure, "failed_add_changes_nothing", "failed add"),
    (clear_ignores_iteration, "clear_during_iteration_raises", "must raise"),
    (inconsistent_index, "index_of_single", "agree with index_of"),
]


@pytest.mark.parametrize(("factory", "name", "message"), ARCHIVE_BREAKS)
def test_each_archive_check_catches_its_break(factory, name, message):
    checks = {c.name: c for c in testing.archive_factory_checks(factory)}
    with pytest.raises(testing.ConformanceError, match=message):
        checks[name]()


def test_the_emitter_evaluator_and_callback_checks_catch_breaks():
    gaussian = plugins.load("emitters", "gaussian")

    def unbounded(archive, *, bounds, batch_size, seed=None):
        return gaussian(archive, bounds=bounds * 100, batch_size=batch_size, seed=seed)

    (ask,) = testing.emitter_factory_checks(unbounded)
    with pytest.raises(testing.ConformanceError, match="outside the bounds"):
        ask()

    class Reversed(LocalEvaluator):
        def evaluate(self, params, seeds):
            out = super().evaluate(params[::-1], seeds[::-1])
            return out

    (same,) = testing.evaluator_checks(Reversed)
    with pytest.raises(testing.ConformanceError, match="differ from the environment"):
        same()

    (hooks,) = testing.callback_checks(object)
    with pytest.raises(testing.ConformanceError, match=r"lfbd\.callbacks\.Callback"):
        hooks()
