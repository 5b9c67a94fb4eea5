"""Encoders on a hand-built mixture where the codes are known, and against sklearn."""

import pickle

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from lfbd.encoders import (
    SENTINEL,
    GMMFrequencyEncoder,
    GMMTopMEncoder,
    GMMTopMLikelihoodEncoder,
    top_m_code,
)
from lfbd.trajectories import TrajectoryBatch

CENTRES = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])


@pytest.fixture(scope="module")
def demos():
    """Four tight, well separated clusters: one mixture component each."""
    rng = np.random.default_rng(0)
    return [c + 0.1 * rng.standard_normal((40, 2)) for c in CENTRES]


@pytest.fixture(scope="module")
def encoder(demos):
    return GMMTopMEncoder(n_components=4, m=3, random_state=0).fit(demos)


def component_of(encoder, centre):
    return int(encoder.gmm_.predict(np.asarray(centre)[None])[0])


def trajectory(counts_per_centre):
    """States sitting on the centres, ``counts_per_centre[i]`` on centre i."""
    return np.concatenate(
        [
            np.repeat(CENTRES[i][None], n, axis=0)
            for i, n in enumerate(counts_per_centre)
        ]
    )


def test_code_lists_components_by_descending_count(encoder):
    code = encoder.encode([trajectory([5, 2, 3, 0])])[0]
    expected = [component_of(encoder, CENTRES[i]) for i in (0, 2, 1)]
    np.testing.assert_array_equal(code, expected)


def test_ties_go_to_the_lower_component_index(encoder):
    code = encoder.encode([trajectory([0, 3, 3, 3])])[0]
    tied = sorted(component_of(encoder, CENTRES[i]) for i in (1, 2, 3))
    np.testing.assert_array_equal(code, tied)


def test_fewer_visited_components_than_m_are_padded(encoder):
    code = encoder.encode([trajectory([4, 0, 0, 0])])[0]
    np.testing.assert_array_equal(
        code, [component_of(encoder, CENTRES[0]), SENTINEL, SENTINEL]
    )


def test_variable_length_batch_matches_one_at_a_time(encoder):
    trajs = [
        trajectory([5, 2, 3, 0]),
        trajectory([1, 0, 0, 7]),
        trajectory([0, 0, 2, 0]),
    ]
    batch = encoder.encode(trajs)
    one_by_one = np.concatenate([encoder.encode([t]) for t in trajs])
    np.testing.assert_array_equal(batch, one_by_one)
    assert batch.shape == (3, 3)


def test_top_m_code_pads_when_m_exceeds_components():
    code = top_m_code(np.array([[0, 2]]), 4)
    np.testing.assert_array_equal(code, [[1, SENTINEL, SENTINEL, SENTINEL]])


@pytest.mark.parametrize("covariance_type", ["full", "tied", "diag", "spherical"])
def test_codes_and_likelihoods_match_sklearn_on_random_trajectories(covariance_type):
    rng = np.random.default_rng(1)
    demos = [rng.normal(size=(50, 2)) * [3, 1] + [0, 2 * (i % 2)] for i in range(10)]
    encoder = GMMTopMEncoder(n_components=8, m=4, covariance_type=covariance_type).fit(
        demos
    )
    trajs = [rng.normal(size=(int(rng.integers(1, 80)), 2)) * 3 for _ in range(40)]
    codes, log_likelihood = encoder.encode_and_score(trajs)
    for i, states in enumerate(trajs):
        labels = encoder.gmm_.predict(states)
        counts = np.bincount(labels, minlength=8)[None]
        np.testing.assert_array_equal(codes[i], top_m_code(counts, 4)[0])
        assert log_likelihood[i] == pytest.approx(encoder.gmm_.score(states), abs=1e-9)


@pytest.mark.parametrize(
    "encoder_cls", [GMMTopMEncoder, GMMTopMLikelihoodEncoder, GMMFrequencyEncoder]
)
def test_backends_agree_on_a_large_variable_length_batch(encoder_cls):
    rng = np.random.default_rng(2)
    demos = [
        rng.normal(size=(60, 3)) + np.array([2.0 * (i % 3), 0, 0]) for i in range(9)
    ]
    trajs = [rng.normal(size=(int(rng.integers(1, 120)), 3)) * 2 for _ in range(300)]
    results = {
        backend: encoder_cls(n_components=12, backend=backend)
        .fit(demos)
        .encode_and_score(trajs)
        for backend in ("numba", "numpy", "sklearn")
    }
    codes, log_likelihood = results["sklearn"]
    for backend in ("numba", "numpy"):
        np.testing.assert_array_equal(results[backend][0], codes)
        np.testing.assert_allclose(
            results[backend][1], log_likelihood, rtol=0, atol=1e-9
        )


def test_unknown_backend_is_named():
    with pytest.raises(
        ValueError, match="backend = 'cuda': Input should be 'numba', 'numpy' or"
    ):
        GMMTopMEncoder(n_components=4, m=2, backend="cuda")


def test_input_forms_agree(encoder):
    array = np.stack([trajectory([5, 2, 3, 0]), trajectory([1, 2, 3, 4])])
    from_array = encoder.encode(array)
    from_list = encoder.encode(list(array))
    from_batch = encoder.encode(TrajectoryBatch.from_array(array))
    np.testing.assert_array_equal(from_array, from_list)
    np.testing.assert_array_equal(from_array, from_batch)


def test_not_fitted_error():
    with pytest.raises(NotFittedError):
        GMMTopMEncoder().encode([np.zeros((3, 2))])


@pytest.mark.parametrize(
    ("states", "message"),
    [
        (np.zeros((3, 3)), "state dimension 3"),
        (np.full((3, 2), np.nan), "NaN"),
        (np.zeros((0, 2)), "no states"),
    ],
)
def test_bad_trajectories_are_named(encoder, states, message):
    with pytest.raises(ValueError, match=message):
        encoder.encode([states])


def test_m_larger_than_k_is_refused(demos):
    with pytest.raises(ValueError, match="m=5 exceeds"):
        GMMTopMEncoder(n_components=4, m=5).fit(demos)


def test_auto_k_selects_by_bic(demos):
    encoder = GMMTopMEncoder(
        n_components="auto", n_components_candidates=[1, 2, 4, 8], m=1
    )
    encoder.fit(demos)
    assert encoder.n_components_ == min(encoder.bic_, key=encoder.bic_.get)
    assert set(encoder.bic_) == {1, 2, 4, 8}
    assert encoder.n_components_ == 4  # four clusters


def test_measure_space_counts_permutations(encoder):
    space = encoder.measure_space
    assert space.discrete and space.dim == 3
    assert space.n_codes == 4 * 3 * 2
    np.testing.assert_array_equal(space.low, [-1, -1, -1])
    np.testing.assert_array_equal(space.high, [3, 3, 3])


def test_likelihood_variant_appends_a_bin(demos):
    encoder = GMMTopMLikelihoodEncoder(n_components=4, m=2, likelihood_bins=5).fit(
        demos
    )
    typical = demos[0][:10]
    far = np.full((10, 2), 5.0)
    codes = encoder.encode([typical, far])
    assert codes.shape == (2, 3)
    assert codes[0, 2] > codes[1, 2]
    assert codes[1, 2] == 0
    assert 0 <= codes[0, 2] <= 4
    assert encoder.measure_space.n_codes == 4 * 3 * 5
    np.testing.assert_array_equal(
        codes[:, :2],
        GMMTopMEncoder(n_components=4, m=2).fit(demos).encode([typical, far]),
    )


def test_frequency_code_sums_to_one(demos):
    encoder = GMMFrequencyEncoder(n_components=4).fit(demos)
    codes = encoder.encode([trajectory([5, 2, 3, 0])])
    assert codes.shape == (1, 4)
    assert codes.sum() == pytest.approx(1.0)
    assert sorted(codes[0]) == pytest.approx([0.0, 0.2, 0.3, 0.5])
    assert not encoder.measure_space.discrete


def test_distance_is_zero_on_equal_codes_and_grows_with_mismatch(encoder):
    codes = encoder.encode(
        # A; A with its first component swapped; that and its others swapped too
        [trajectory([5, 2, 3, 0]), trajectory([0, 2, 3, 5]), trajectory([0, 3, 2, 5])]
    )
    d = encoder.distance(codes[:, None], codes[None, :])
    assert d.shape == (3, 3)
    np.testing.assert_allclose(np.diag(d), 0.0)
    np.testing.assert_allclose(d, d.T)
    assert 0 < d[0, 1] < d[0, 2]


def test_bhattacharyya_of_separated_components_is_large(encoder):
    b = encoder.bhattacharyya_
    assert b.shape == (4, 4)
    np.testing.assert_allclose(np.diag(b), 0.0)
    assert b[~np.eye(4, dtype=bool)].min() > 100


def test_encoders_pickle(encoder):
    again = pickle.loads(pickle.dumps(encoder))
    traj = [trajectory([5, 2, 3, 0])]
    np.testing.assert_array_equal(again.encode(traj), encoder.encode(traj))


# -- standardize --------------------------------------------------------------


@pytest.fixture(scope="module")
def stretched(demos):
    """The four clusters with x in millimetres: one dimension 1000x the other."""
    return [d * np.array([1000.0, 1.0]) for d in demos]


@pytest.mark.parametrize(
    "encoder_cls", [GMMTopMEncoder, GMMTopMLikelihoodEncoder, GMMFrequencyEncoder]
)
def test_standardize_is_the_mixture_of_the_standardised_states(stretched, encoder_cls):
    from sklearn.preprocessing import StandardScaler

    kwargs = {"n_components": 4, "random_state": 0}
    if encoder_cls is not GMMFrequencyEncoder:
        kwargs["m"] = 3
    scaled = encoder_cls(**kwargs, standardize=True).fit(stretched)
    scaler = StandardScaler().fit(np.concatenate(stretched))
    by_hand = encoder_cls(**kwargs).fit([scaler.transform(d) for d in stretched])
    trajectories = [
        np.random.default_rng(i).uniform(-500, 10_500, (30, 2)) * [1, 0.001]
        for i in range(20)
    ]
    codes, log_likelihood = scaled.encode_and_score(trajectories)
    expected_codes, expected_ll = by_hand.encode_and_score(
        [scaler.transform(t) for t in trajectories]
    )
    np.testing.assert_array_equal(codes, expected_codes)
    np.testing.assert_allclose(log_likelihood, expected_ll, rtol=0, atol=1e-9)
    np.testing.assert_allclose(scaled.scaler_.mean_, scaler.mean_)
    assert by_hand.scaler_ is None


def test_standardize_reports_components_in_state_units(stretched):
    encoder = GMMTopMEncoder(n_components=4, m=3, standardize=True).fit(stretched)
    means = encoder.component_means()
    expected = CENTRES * [1000.0, 1.0]
    for centre in expected:  # each centre is one component's mean
        assert np.abs(means - centre).max(axis=1).min() < 0.2 * 1000
    spread = np.sqrt(np.diagonal(encoder.component_covariances(), axis1=1, axis2=2))
    np.testing.assert_allclose(spread.mean(axis=0), [100.0, 0.1], rtol=0.3)


def test_standardize_survives_saving_and_refuses_a_mismatch(stretched, tmp_path):
    from lfbd.store._encoder_files import load_encoder, save_encoder

    encoder = GMMTopMEncoder(n_components=4, m=3, standardize=True).fit(stretched)
    save_encoder(encoder, "gmm-topm", tmp_path)
    loaded = load_encoder(tmp_path)
    assert loaded.standardize and loaded.scaler_ is not None
    np.testing.assert_array_equal(loaded.scaler_.scale_, encoder.scaler_.scale_)
    np.testing.assert_array_equal(loaded.encode(stretched), encoder.encode(stretched))
    meta, arrays = encoder.get_state()
    with pytest.raises(ValueError, match="standardize=False, but the saved one"):
        GMMTopMEncoder(n_components=4, m=3).set_state(meta, arrays)


def test_standardize_must_be_a_bool():
    with pytest.raises(
        ValueError, match="standardize = 'yes': Input should be a valid"
    ):
        GMMTopMEncoder(n_components=4, m=3, standardize="yes")
