"""TrajectoryBatch: flat storage of variable-length trajectories."""

import numpy as np
import pytest

from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch


def test_from_list_keeps_each_trajectory():
    trajs = [np.arange(6.0).reshape(3, 2), np.arange(2.0).reshape(1, 2)]
    batch = TrajectoryBatch.from_list(trajs)
    assert len(batch) == 2 and batch.state_dim == 2
    np.testing.assert_array_equal(batch.lengths, [3, 1])
    np.testing.assert_array_equal(batch.offsets, [0, 3, 4])
    np.testing.assert_array_equal(batch[0], trajs[0])
    np.testing.assert_array_equal(batch[-1], trajs[1])
    np.testing.assert_array_equal(batch.trajectory_index, [0, 0, 0, 1])
    assert [len(t) for t in batch] == [3, 1]


def test_padding_round_trip():
    trajs = [np.ones((3, 2)), 2 * np.ones((1, 2))]
    padded = TrajectoryBatch.from_list(trajs).to_padded(fill=-1.0)
    assert padded.shape == (2, 3, 2)
    np.testing.assert_array_equal(padded[1, 1:], -1.0)
    again = TrajectoryBatch.from_array(np.ones((4, 5, 3)))
    assert again.to_padded().shape == (4, 5, 3)


def test_as_trajectory_batch_accepts_all_forms():
    array = np.random.default_rng(0).normal(size=(3, 4, 2))
    for form in (array, list(array), TrajectoryBatch.from_array(array)):
        np.testing.assert_array_equal(
            as_trajectory_batch(form).states, array.reshape(12, 2)
        )


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match=r"Trajectory 1 has shape \(3,\)"):
        TrajectoryBatch.from_list([np.zeros((2, 2)), np.zeros(3)])
    with pytest.raises(ValueError, match="different state dimensions"):
        TrajectoryBatch.from_list([np.zeros((2, 2)), np.zeros((2, 3))])
    with pytest.raises(ValueError, match=r"\(n, T, state_dim\)"):
        TrajectoryBatch.from_array(np.zeros((2, 2)))
    with pytest.raises(IndexError):
        TrajectoryBatch.from_array(np.zeros((2, 2, 2)))[2]


# -- resample --------------------------------------------------------------------------


def _reference_arc_length(trajectory, length):
    """One trajectory at a time with np.interp on the cumulative arc length."""
    s = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(trajectory, axis=0), axis=1))]
    )
    if s[-1] == 0:
        return np.repeat(trajectory[:1], length, axis=0)
    q = np.linspace(0, s[-1], length)
    return np.stack(
        [np.interp(q, s, trajectory[:, k]) for k in range(trajectory.shape[1])], 1
    )


def test_resample_by_arc_length_matches_a_per_trajectory_interpolation():
    from lfbd.trajectories import resample

    rng = np.random.default_rng(0)
    trajectories = [
        np.cumsum(rng.exponential(size=(int(t), 3)), axis=0)
        for t in rng.integers(2, 40, 30)
    ]
    trajectories.append(np.ones((5, 3)))  # standing still
    trajectories.append(np.zeros((1, 3)))  # one state
    got = resample(trajectories, 17, by="arc_length")
    expected = np.stack([_reference_arc_length(t, 17) for t in trajectories])
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_resample_by_time_keeps_the_ends_and_interpolates_linearly():
    from lfbd.trajectories import resample

    trajectory = np.stack([np.arange(5.0), np.arange(5.0) ** 2], 1)
    got = resample([trajectory], 9)[0]
    np.testing.assert_allclose(got[:, 0], np.linspace(0, 4, 9))
    np.testing.assert_allclose(got[[0, -1]], trajectory[[0, -1]])
    np.testing.assert_allclose(got[1, 1], 0.5)  # halfway between 0 and 1


def test_resample_refuses_bad_arguments():
    from lfbd.trajectories import resample

    with pytest.raises(ValueError, match="at least 2"):
        resample([np.zeros((3, 2))], 1)
    with pytest.raises(ValueError, match="'time' or 'arc_length'"):
        resample([np.zeros((3, 2))], 5, by="speed")


def test_check_trajectories_names_what_and_the_fault():
    from lfbd.trajectories import check_trajectories

    good = [np.zeros((3, 2)), np.ones((4, 2))]
    batch = check_trajectories(good, 2, what="demonstrations")
    assert len(batch) == 2 and batch.state_dim == 2
    assert check_trajectories(batch) is batch
    with pytest.raises(ValueError, match="demonstrations have state dimension 2"):
        check_trajectories(good, 3, what="demonstrations")
    with pytest.raises(ValueError, match="rollouts: trajectory 1 has no states"):
        check_trajectories([np.zeros((3, 2)), np.zeros((0, 2))], what="rollouts")
    bad = [np.zeros((3, 2)), np.array([[0.0, 1.0], [np.nan, 0.0]])]
    with pytest.raises(ValueError, match="trajectory 1 holds a NaN or infinite"):
        check_trajectories(bad)
    with pytest.raises(ValueError, match=r"^states: Trajectory 0 has shape"):
        check_trajectories([np.zeros(3)], what="states")
