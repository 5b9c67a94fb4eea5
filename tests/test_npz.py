"""``save_npz``: deflated where deflating pays, read back by ``np.load`` alike."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest

from lfbd.utils._npz import save_npz


def _written(arrays) -> bytes:
    buffer = io.BytesIO()
    save_npz(buffer, arrays)
    return buffer.getvalue()


def test_random_floats_are_stored_and_the_rest_deflated_and_all_read_back():
    rng = np.random.default_rng(0)
    arrays = {
        "field/solution": rng.uniform(-1, 1, size=(5000, 201)),  # does not deflate
        "field/measures": rng.integers(0, 20, size=(5000, 7)).astype(np.float64),
        "field/valid": rng.random(5000) < 0.3,
        "header": np.array('{"format_version": 3}'),
        "empty": np.zeros((0, 4)),
    }
    data = _written(arrays)
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        methods = {i.filename: i.compress_type for i in archive.infolist()}
    assert methods == {
        "field/solution.npy": zipfile.ZIP_STORED,
        "field/measures.npy": zipfile.ZIP_DEFLATED,
        "field/valid.npy": zipfile.ZIP_DEFLATED,
        "header.npy": zipfile.ZIP_DEFLATED,
        "empty.npy": zipfile.ZIP_DEFLATED,
    }
    with np.load(io.BytesIO(data), allow_pickle=False) as loaded:
        assert sorted(loaded.files) == sorted(arrays)
        for name, array in arrays.items():
            assert loaded[name].dtype == array.dtype
            np.testing.assert_array_equal(loaded[name], array)
    assert _written(arrays) == data  # the same arrays, the same bytes


def test_object_arrays_are_refused():
    with pytest.raises(ValueError, match="pickle"):
        _written({"bad": np.array([{"a": 1}], dtype=object)})
