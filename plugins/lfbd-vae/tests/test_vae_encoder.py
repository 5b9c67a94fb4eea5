"""The ``vae`` encoder: conformance, codes, likelihood, persistence, any length."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lfbd import testing
from lfbd.envs import make
from lfbd.registry import _plugins as plugins
from lfbd.store._encoder_files import load_encoder, save_encoder
from lfbd_vae import VAEEncoder, _model

SMALL = {"iterations": 300, "hidden": (32, 16), "random_state": 0}


@pytest.fixture(scope="module")
def demos():
    return make("planning").demos()


@pytest.fixture(scope="module")
def fitted(demos):
    return VAEEncoder(**SMALL).fit(demos)


@testing.parametrize_with_checks(
    [testing.encoder_checks(VAEEncoder(**SMALL), name="vae")]
)
def test_vae_conforms(check):
    check()


def test_found_through_its_entry_point_only():
    assert plugins.load("encoders", "vae") is VAEEncoder
    assert plugins.available("encoders")["vae"].startswith("lfbd-vae")


def test_codes_are_posterior_means_inside_the_measure_space(fitted, demos):
    codes = fitted.encode(demos)
    space = fitted.measure_space
    assert codes.shape == (len(demos), 6) and not space.discrete
    assert np.all((codes >= space.low) & (codes <= space.high))
    assert np.all(space.low <= -3) and np.all(space.high >= 3)
    # Distinct demonstrations get distinct codes.
    assert len(np.unique(np.round(codes, 6), axis=0)) == len(demos)


def test_demonstrations_score_higher_than_random_paths(fitted, demos):
    env = make("planning")
    params = np.random.default_rng(1).uniform(-5, 5, (200, env.param_dim))
    random_paths = env.evaluate(params).states
    assert np.median(fitted.log_likelihood(demos)) > np.median(
        fitted.log_likelihood(random_paths)
    )


def test_trajectories_of_any_length_are_encoded(fitted):
    rng = np.random.default_rng(0)
    lengths = [2, 17, 50, 151]
    trajectories = [np.cumsum(rng.normal(size=(t, 2)), axis=0) for t in lengths]
    codes, likelihood = fitted.encode_and_score(trajectories)
    assert codes.shape == (4, 6) and np.all(np.isfinite(likelihood))


def test_arc_length_resampling_ignores_speed(demos):
    encoder = VAEEncoder(**SMALL, resample="arc_length").fit(demos)
    path = demos[0]
    slow_start = np.concatenate([np.repeat(path[:1], 20, axis=0), path])
    np.testing.assert_allclose(
        encoder.encode([slow_start]), encoder.encode([path]), atol=1e-9
    )


def test_training_is_deterministic_and_seeded(demos):
    a = VAEEncoder(**SMALL).fit(demos).encode(demos)
    b = VAEEncoder(**SMALL).fit(demos).encode(demos)
    c = VAEEncoder(**{**SMALL, "random_state": 1}).fit(demos).encode(demos)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_saved_without_pickle_and_reloaded(fitted, demos, tmp_path):
    save_encoder(fitted, "vae", tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["encoder.json", "encoder.npz"]
    with np.load(tmp_path / "encoder.npz", allow_pickle=False) as arrays:
        assert any(key.startswith("weight.") for key in arrays.files)
    again = load_encoder(tmp_path)
    np.testing.assert_array_equal(again.encode(demos), fitted.encode(demos))
    np.testing.assert_array_equal(again.measure_space.low, fitted.measure_space.low)
    assert again.fitted_summary() == fitted.fitted_summary()


def test_free_bits_keep_latent_dimensions_in_use(demos):
    """The plain ELBO lets most dimensions collapse onto the prior (their codes do
    not vary over the demonstrations); a KL floor per dimension keeps them."""
    settings = {**SMALL, "iterations": 3000}
    plain = VAEEncoder(**settings).fit(demos)
    floored = VAEEncoder(**settings, free_bits=1.0).fit(demos)
    assert plain.active_dims_ <= 3
    assert floored.active_dims_ == 6
    assert floored.fitted_summary() == {
        "latent_dim": 6,
        "active_dims": 6,
        "code_dim": 6,
    }
    spread = floored.encode(demos).var(axis=0)
    assert spread.min() > 0.01


def test_principal_codes_whiten_the_demonstrations_codes(demos, tmp_path):
    settings = {**SMALL, "iterations": 3000, "free_bits": 1.0}
    latent = VAEEncoder(**settings).fit(demos)
    principal = VAEEncoder(**settings, code_space="principal").fit(demos)
    codes = principal.encode(demos)
    k = codes.shape[1]
    assert 1 <= k < 6 and principal.measure_space.dim == k
    assert principal.fitted_summary()["code_dim"] == k
    np.testing.assert_allclose(codes.mean(axis=0), 0, atol=1e-9)
    np.testing.assert_allclose(np.cov(codes.T), np.eye(k), atol=1e-6)
    # the same network: the principal codes are a linear map of the latent ones
    mu = latent.encode(demos)
    np.testing.assert_allclose(
        codes, (mu - principal.code_mean_) @ principal.code_axes_.T
    )
    assert principal.encode([]).shape == (0, k)
    save_encoder(principal, "vae", tmp_path)
    np.testing.assert_array_equal(load_encoder(tmp_path).encode(demos), codes)


def test_bad_free_bits_and_code_space_are_named():
    import lfbd

    for key, value in (("free_bits", -1.0), ("code_space", "archive")):
        with pytest.raises(lfbd.ConfigError, match=key):
            lfbd.load_config("planning-multimodal-vae", [f"encoder.{key}={value}"])


def test_weights_that_do_not_fit_the_hyper_parameters_are_refused(fitted):
    meta, arrays = fitted.get_state()
    with pytest.raises(ValueError, match="do not fit its hyper-parameters"):
        VAEEncoder(**{**SMALL, "hidden": (8,)}).set_state(meta, arrays)


def test_samples_from_the_prior_have_the_trajectory_shape(fitted):
    samples = fitted.sample(10, seed=3)
    assert samples.shape == (10, 50, 2)
    np.testing.assert_array_equal(samples, fitted.sample(10, seed=3))


def test_a_run_with_the_cvt_archive(tmp_path):
    import lfbd

    result = lfbd.run(
        "planning-multimodal",
        overrides={
            "evaluations": 3000,
            "initial_samples": 1000,
            "encoder": {"name": "vae", **{**SMALL, "hidden": [32, 16]}},
            "archive": {"name": "cvt", "centroids": 200, "samples": 5000},
        },
        out=tmp_path / "run",
        progress=False,
    )
    assert result.summary["valid_solutions"] > 0
    assert result.summary["encoder"]["latent_dim"] == 6
    assert 0 <= result.summary["encoder"]["active_dims"] <= 6
    loaded = lfbd.load_run(tmp_path / "run")
    data = loaded.archive.data()
    np.testing.assert_allclose(
        loaded.encoder.encode(loaded.valid_trajectories()),
        data["measures"][data["valid"]],
    )


def test_the_hashed_archive_refuses_vae_codes():
    import lfbd

    with pytest.raises(ValueError, match=r"(?i)discrete|integer|hashed"):
        lfbd.run(
            "planning-multimodal",
            overrides={
                "evaluations": 2000,
                "initial_samples": 1000,
                "encoder": {"name": "vae", **SMALL},
            },
            save=False,
            progress=False,
        )


@pytest.mark.slow
def test_highway_episodes_of_different_lengths_are_encoded():
    pytest.importorskip("lfbd_highway")
    from lfbd.utils._seeding import rollout_seeds

    env = make("highway")
    demos = env.demos()
    encoder = VAEEncoder(**SMALL).fit(demos)
    params = np.random.default_rng(0).uniform(
        env.param_bounds[:, 0], env.param_bounds[:, 1], (12, env.param_dim)
    )
    rollouts = env.evaluate(params, rollout_seeds(0, 0, 12))
    assert len(set(rollouts.states.lengths.tolist())) > 1  # crashes end episodes early
    codes, likelihood = encoder.encode_and_score(rollouts.states)
    assert codes.shape == (12, 6) and np.all(np.isfinite(likelihood))
    assert np.median(encoder.log_likelihood(demos)) > np.median(likelihood)


SHARED = """
import sys
import numpy as np, torch
from lfbd_vae import VAEEncoder
rng = np.random.default_rng(0)
demos = [np.cumsum(rng.normal(size=(30, 2)), axis=0) for _ in range(4)]
threads = {"none": None, "default": 1, "two": 2}[sys.argv[1]]
kwargs = {} if sys.argv[1] == "default" else {"threads": threads}
encoder = VAEEncoder(latent_dim=2, n_points=10, iterations=5, **kwargs).fit(demos)
print(torch.get_num_threads())
"""


@pytest.mark.parametrize(
    ("share", "threads", "expected"),
    [("1", "two", "1"), ("2", "two", "2"), ("2", "none", "2"), ("2", "default", "1")],
)
def test_the_vae_keeps_torch_to_its_threads_within_the_process_share(
    share, threads, expected
):
    """A sweep worker or Ray actor says its share in LFBD_CPU_SHARE; torch, which
    would start one thread per core, keeps to it, and to one thread unless the
    encoder's ``threads`` asks for more."""
    import os
    import subprocess
    import sys

    if len(os.sched_getaffinity(0)) < int(share):
        pytest.skip(f"needs {share} cores")
    env = {**os.environ, "LFBD_CPU_SHARE": share}
    done = subprocess.run(
        [sys.executable, "-c", SHARED, threads], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[-1] == expected


def test_share_threads_lowers_torch_to_the_share_in_this_process(monkeypatch):
    """The same rule in this process, from torch's default of a thread per core."""
    before = torch.get_num_threads()
    monkeypatch.setenv("LFBD_CPU_SHARE", "1")
    try:
        torch.set_num_threads(2)
        _model.share_threads(None)  # as many as the share allows
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def _flushing_supported() -> bool:
    """x86 CPUs can flush subnormals; elsewhere ``set_flush_denormal`` says False."""
    supported = torch.set_flush_denormal(True)
    torch.set_flush_denormal(False)
    return supported


needs_flushing = pytest.mark.skipif(
    not _flushing_supported(), reason="this CPU cannot flush subnormals"
)


@needs_flushing
def test_training_flushes_subnormals_and_leaves_the_thread_as_it_found_it(
    demos, monkeypatch
):
    """Adam's first moments of dead ReLU units get stuck at the smallest subnormal,
    which makes every step several milliseconds slower; training flushes them, and
    the rest of the process keeps IEEE arithmetic."""
    seen = []
    loss = _model.VAE.free_bits_loss

    def recording(self, *args, **kwargs):
        seen.append(_model._subnormals_flushed())
        return loss(self, *args, **kwargs)

    monkeypatch.setattr(_model.VAE, "free_bits_loss", recording)
    assert not _model._subnormals_flushed()
    VAEEncoder(**{**SMALL, "iterations": 3}).fit(demos)
    assert seen == [True, True, True]
    assert not _model._subnormals_flushed()
    assert torch.tensor(1e-40).item() != 0.0


@needs_flushing
def test_flushing_subnormals_restores_the_mode_it_found():
    _subnormals_flushed = _model._subnormals_flushed
    flushing_subnormals = _model.flushing_subnormals
    with pytest.raises(RuntimeError), flushing_subnormals():
        assert _subnormals_flushed()
        raise RuntimeError("a failed step")
    assert not _subnormals_flushed()
    torch.set_flush_denormal(True)
    try:
        with flushing_subnormals():
            pass
        assert _subnormals_flushed()
    finally:
        torch.set_flush_denormal(False)
