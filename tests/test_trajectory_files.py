"""``lfbd.store._trajectory_files``: each demonstration format reads back what was
written (the bad files and their one-sentence errors are in test_bad_input and the
fuzzers)."""

from __future__ import annotations

import numpy as np
import pytest

from lfbd.store._trajectory_files import (
    TrajectoryFileError,
    load_demos,
    load_trajectory,
)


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


def test_a_csv_error_names_the_files_line(tmp_path):
    rows = ["x,y", *(f"{i},{i / 2}" for i in range(17)), "17,nan", "18,9"]
    path = tmp_path / "query.csv"
    path.write_text("\n".join(rows) + "\n")  # the NaN is state 17, on line 19
    with pytest.raises(TrajectoryFileError) as refused:
        load_trajectory(path, 2)
    assert str(refused.value) == (
        f"{path}, line 19: value 2 is nan (NaN or inf); every state must be finite."
    )
    path.write_text("x,y\n1,2\n\n3,four\n")  # a blank line is still counted
    with pytest.raises(TrajectoryFileError, match=r"query\.csv, line 4: "):
        load_trajectory(path, 2)
