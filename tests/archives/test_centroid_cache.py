"""CVT centroids are computed once per machine, and a cache file is never trusted
unless it holds exactly what it should."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest
from ribs.archives import CVTArchive

from lfbd.archives import _centroid_cache
from lfbd.archives._centroid_cache import cache_folder, cached_centroids

RANGES = [(-1.0, 1.0), (0.0, 2.0)]
N, SAMPLES, SEED = 40, 2000, 3


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LFBD_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "cvt-centroids"


def _fresh() -> np.ndarray:
    """What ribs computes itself for the same arguments."""
    return CVTArchive(
        solution_dim=1, centroids=N, ranges=RANGES, samples=SAMPLES, seed=SEED
    ).centroids


def _no_kmeans(monkeypatch):
    import ribs.archives

    def refuse(**kwargs):
        raise AssertionError("k-means ran although the cache holds the centroids")

    monkeypatch.setattr(ribs.archives, "k_means_centroids", refuse)


def test_the_cache_gives_ribs_own_centroids_and_computes_them_once(cache, monkeypatch):
    first = cached_centroids(N, RANGES, SAMPLES, SEED)
    np.testing.assert_array_equal(first, _fresh())  # bit-identical
    (file,) = cache.glob("*.npz")
    _no_kmeans(monkeypatch)
    np.testing.assert_array_equal(cached_centroids(N, RANGES, SAMPLES, SEED), first)
    assert list(cache.glob("*.npz")) == [file]


def test_every_argument_is_part_of_the_key(cache):
    cached_centroids(N, RANGES, SAMPLES, SEED)
    cached_centroids(N, RANGES, SAMPLES, SEED + 1)
    cached_centroids(N, [(-1.0, 1.0), (0.0, 2.5)], SAMPLES, SEED)
    cached_centroids(N, RANGES, SAMPLES + 1, SEED)
    cached_centroids(N + 1, RANGES, SAMPLES, SEED)
    assert len(list(cache.glob("*.npz"))) == 5


def _tamper(file, how):
    with np.load(file) as npz:
        centroids, digest = npz["centroids"].copy(), str(npz["sha256"])
    if how == "a value moved":
        centroids[0, 0] += 1e-3
        np.savez(file, centroids=centroids, sha256=np.array(digest))
    elif how == "moved, digest recomputed, outside the bounds":
        import hashlib

        centroids[0, 0] = 5.0
        forged = hashlib.sha256(centroids.tobytes()).hexdigest()
        np.savez(file, centroids=centroids, sha256=np.array(forged))
    elif how == "a NaN":
        centroids[1, 1] = np.nan
        np.savez(file, centroids=centroids, sha256=np.array(digest))
    elif how == "another shape":
        np.savez(file, centroids=centroids[:-1], sha256=np.array(digest))
    elif how == "no digest":
        np.savez(file, centroids=centroids)
    elif how == "a pickle":
        file.write_bytes(pickle.dumps(centroids))
    elif how == "truncated":
        file.write_bytes(file.read_bytes()[:100])
    elif how == "a FIFO":
        file.unlink()
        os.mkfifo(file)
    else:
        raise AssertionError(how)


@pytest.mark.parametrize(
    "how",
    [
        "a value moved",
        "moved, digest recomputed, outside the bounds",
        "a NaN",
        "another shape",
        "no digest",
        "a pickle",
        "truncated",
        "a FIFO",
    ],
)
def test_a_bad_cache_file_is_recomputed_and_replaced(cache, how):
    expected = cached_centroids(N, RANGES, SAMPLES, SEED)
    (file,) = cache.glob("*.npz")
    _tamper(file, how)
    np.testing.assert_array_equal(cached_centroids(N, RANGES, SAMPLES, SEED), expected)
    assert file.is_file() and not file.is_symlink()
    with np.load(file, allow_pickle=False) as npz:  # replaced by a good one
        np.testing.assert_array_equal(npz["centroids"], expected)


def _plant(cache) -> None:
    """The attack: 40 copies of one centroid, with their own (right) digest."""
    import hashlib

    expected = cached_centroids(N, RANGES, SAMPLES, SEED)
    (file,) = cache.glob("*.npz")
    planted = np.repeat(expected[:1], N, axis=0)
    digest = hashlib.sha256(planted.tobytes()).hexdigest()
    np.savez(file, centroids=planted, sha256=np.array(digest))


@pytest.mark.parametrize("who", ["group-writable folder", "others' file", "a link"])
def test_a_cache_other_users_can_write_is_not_trusted(cache, tmp_path, who):
    """The digest detects damage, not substitution: a planted file was used."""
    _plant(cache)
    (file,) = cache.glob("*.npz")
    if who == "group-writable folder":
        cache.chmod(0o775)
    elif who == "others' file":
        if os.getuid() != 0:
            pytest.skip("giving a file to another user needs root")
        os.chown(file, 12345, -1)
    else:
        real = tmp_path / "elsewhere.npz"
        file.rename(real)
        file.symlink_to(real)
    _centroid_cache._WARNED.clear()
    with pytest.warns(UserWarning, match="can be written by another user"):
        used = cached_centroids(N, RANGES, SAMPLES, SEED)
    np.testing.assert_array_equal(used, _fresh())
    assert len(np.unique(used, axis=0)) == N
    with np.load(file, allow_pickle=False) as npz:  # nothing written there
        assert len(np.unique(npz["centroids"], axis=0)) == 1


def test_off_or_unwritable_only_costs_the_computation(tmp_path, monkeypatch):
    monkeypatch.setenv("LFBD_CACHE_DIR", "off")
    assert cache_folder() is None
    np.testing.assert_array_equal(cached_centroids(N, RANGES, SAMPLES, SEED), _fresh())
    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("LFBD_CACHE_DIR", str(blocked))
    np.testing.assert_array_equal(cached_centroids(N, RANGES, SAMPLES, SEED), _fresh())


def test_a_cvt_run_uses_the_cache(cache, monkeypatch):
    from lfbd.archives import cvt
    from lfbd.measure_space import MeasureSpace

    space = MeasureSpace(
        low=np.array([-1.0, 0.0]), high=np.array([1.0, 2.0]), discrete=False
    )
    built = cvt(
        solution_dim=3, measure_space=space, seed=SEED, centroids=N, samples=SAMPLES
    )
    np.testing.assert_array_equal(built.centroids, _fresh())
    _no_kmeans(monkeypatch)
    again = cvt(
        solution_dim=3, measure_space=space, seed=SEED, centroids=N, samples=SAMPLES
    )
    np.testing.assert_array_equal(again.centroids, built.centroids)
    assert _centroid_cache.cache_folder() == cache
