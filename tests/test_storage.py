"""Archive files: one .npz with a JSON header, round trips for every archive type."""

import json
import math

import numpy as np
import pytest

from lfbd.archives import cvt, grid, hashed
from lfbd.encoders import MeasureSpace
from lfbd.store import EXTRA_FIELDS
from lfbd.store._archive_file import load_archive, read_header, save_archive

SPACE = MeasureSpace(np.full(2, -1.0), np.full(2, 4.0), True, math.perm(5, 2))


def filled(factory, **kwargs):
    archive = factory(
        solution_dim=3,
        measure_space=SPACE,
        extra_fields=EXTRA_FIELDS,
        qd_score_offset=-10.0,
        seed=0,
        **kwargs,
    )
    rng = np.random.default_rng(0)
    n = 200
    archive.add(
        rng.normal(size=(n, 3)),
        rng.normal(size=n),
        rng.integers(-1, 5, size=(n, 2)).astype(float),
        valid=rng.random(n) > 0.5,
        log_likelihood=rng.normal(size=n),
        rollout_seed=rng.integers(0, 2**63, size=n, dtype=np.uint64),
    )
    return archive


@pytest.mark.parametrize(
    ("name", "factory", "kwargs"),
    [
        ("hashed", hashed, {}),
        ("grid", grid, {}),
        ("cvt", cvt, {"centroids": 30, "samples": 3000}),
    ],
)
def test_round_trip(tmp_path, name, factory, kwargs):
    archive = filled(factory, **kwargs)
    path = tmp_path / "archive.npz"
    save_archive(
        path,
        archive,
        archive_type=name,
        archive_kwargs=kwargs,
        encoder="gmm-topm",
        measure_space=SPACE,
        extra_fields=EXTRA_FIELDS,
        qd_score_offset=-10.0,
    )
    loaded = load_archive(path)
    assert type(loaded) is type(archive)
    a, b = archive.data(), loaded.data()
    order_a, order_b = np.argsort(a["index"]), np.argsort(b["index"])
    for field in a:
        np.testing.assert_array_equal(a[field][order_a], b[field][order_b])
    assert loaded.stats.qd_score == pytest.approx(archive.stats.qd_score)


def test_file_is_readable_with_numpy_alone(tmp_path):
    archive = filled(hashed)
    path = tmp_path / "a.npz"
    save_archive(
        path,
        archive,
        archive_type="hashed",
        archive_kwargs={},
        encoder="gmm-topm",
        measure_space=SPACE,
        extra_fields=EXTRA_FIELDS,
        qd_score_offset=-10.0,
    )
    with np.load(path, allow_pickle=False) as npz:
        header = json.loads(str(npz["header"]))
        assert len(npz["field/solution"]) == len(archive)
    assert header["format_version"] == 1
    assert header["archive_type"] == "hashed" and header["encoder"] == "gmm-topm"
    assert header["num_elites"] == len(archive)
    assert not (tmp_path / "a.npz.tmp").exists()


def test_not_an_archive(tmp_path):
    path = tmp_path / "x.npz"
    np.savez(path, a=np.zeros(3))
    with pytest.raises(ValueError, match="not an lfbd archive"):
        read_header(path)
