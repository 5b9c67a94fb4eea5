"""``lfbd.store._trajectory_files``: each demonstration format reads back what was
written (the bad files and their one-sentence errors are in test_bad_input and the
fuzzers)."""

from __future__ import annotations

import numpy as np

from lfbd.store._trajectory_files import load_demos


def test_an_npy_of_shape_n_t_d_is_n_demonstrations(tmp_path):
    written = np.random.default_rng(0).normal(size=(3, 7, 2))
    np.save(tmp_path / "demos.npy", written)
    read = load_demos(tmp_path / "demos.npy", 2)
    assert len(read) == 3
    for demo, expected in zip(read, written, strict=True):
        np.testing.assert_array_equal(demo, expected)


def test_an_npz_holds_demonstrations_of_different_lengths(tmp_path):
    rng = np.random.default_rng(1)
    written = [rng.normal(size=(n, 2)) for n in (5, 9)]
    np.savez(tmp_path / "demos.npz", short=written[0], long=written[1])
    read = load_demos(tmp_path / "demos.npz", 2)
    assert [len(d) for d in read] == [5, 9]
    for demo, expected in zip(read, written, strict=True):
        np.testing.assert_array_equal(demo, expected)
