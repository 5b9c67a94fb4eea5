"""CVT centroids computed once per machine: a cache in the user's cache folder.

A CVT archive's centroids are the k-means of ``samples`` uniform points of the measure
space (`ribs.archives.k_means_centroids`); the paper's 10^4 centroids over 10^5
samples take about 20 s, against a search of under a second. They depend only on the
number of centroids, the bounds, the samples, the seed and the library versions, so
every run and sweep task with the same ones can share them.

The cache is content-addressed: a file's name is the SHA-256 of everything the
centroids depend on, and the file holds the centroids with the SHA-256 of their bytes.
A file is used only when it is a plain ``.npz`` of the right shape, finite, inside the
bounds and matching its digest; anything else is recomputed and replaced, never
trusted. Results are bit-identical with and without the cache (the same function, the
same arguments).

The digest detects damage, not substitution: whoever can write the folder decides
the centroids. So, as ssh treats a key file, a cache file or folder that another user
owns or that its group or others may write (a link included) is not trusted: the
centroids are computed afresh, nothing is written there, and one warning says why.

Where: ``$LFBD_CACHE_DIR``, else ``$XDG_CACHE_HOME/lfbd``, else ``~/.cache/lfbd``, in
``cvt-centroids/``. ``LFBD_CACHE_DIR=off`` turns the cache off; a folder that cannot be
written only costs the recomputation.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lfbd.utils._atomic import atomic_path, make_folder
from lfbd.utils._safe_read import UnsafeFileError, read_npz

#: Bump when the file layout changes: older files are then simply not found.
_FORMAT = 1


def cache_folder() -> Path | None:
    """The folder of cached centroids, or None when ``LFBD_CACHE_DIR=off``."""
    root = os.environ.get("LFBD_CACHE_DIR")
    if root == "off":
        return None
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(
            os.path.expanduser("~"), ".cache"
        )
        root = os.path.join(base, "lfbd")
    return Path(root) / "cvt-centroids"


#: Folders already warned about in this process (one warning each).
_WARNED: set[Path] = set()


def _untrusted(paths: Sequence[Path]) -> Path | None:
    """The first of ``paths`` (those that exist) that another user could have
    written: a link, owned by neither this user nor root, or writable by its group
    or by others; None when all are this user's alone."""
    me = os.getuid() if hasattr(os, "getuid") else None
    for path in paths:
        try:
            info = os.lstat(path)
        except (FileNotFoundError, NotADirectoryError):  # not there: nothing to trust
            continue
        except OSError:
            return path
        if me is None:  # no owners to compare (Windows): the folder's ACLs decide
            continue
        shared = info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
        if stat.S_ISLNK(info.st_mode) or info.st_uid not in (me, 0) or shared:
            return path
    return None


def _warn_untrusted(where: Path) -> None:
    if where in _WARNED:
        return
    _WARNED.add(where)
    warnings.warn(
        f"lfbd: the CVT centroid cache {str(where)!r} can be written by another user, "
        "so it is not used (the centroids are computed afresh). Make it yours alone "
        "(chmod go-w), or set LFBD_CACHE_DIR to a folder of your own.",
        UserWarning,
        stacklevel=3,
    )


def _key(n: int, ranges: Sequence[tuple[float, float]], samples: int, seed: int) -> str:
    """The SHA-256 of everything the centroids depend on."""
    import ribs
    import sklearn

    what = {
        "format": _FORMAT,
        "centroids": int(n),
        "ranges": [[float(low).hex(), float(high).hex()] for low, high in ranges],
        "samples": int(samples),
        "seed": int(seed),
        "ribs": ribs.__version__,
        "sklearn": sklearn.__version__,
        "numpy": np.__version__,
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()


def _verified(
    path: Path, n: int, ranges: Sequence[tuple[float, float]]
) -> np.ndarray | None:
    """The centroids of ``path`` if it holds exactly what it should, else None."""
    try:
        arrays = read_npz(path)
    except (OSError, UnsafeFileError):
        return None
    centroids, digest = arrays.get("centroids"), arrays.get("sha256")
    if (
        centroids is None
        or digest is None
        or digest.dtype.kind != "U"
        or centroids.dtype != np.float64
        or centroids.shape != (n, len(ranges))
        or str(digest) != hashlib.sha256(centroids.tobytes()).hexdigest()
    ):
        return None
    low, high = np.asarray(ranges, dtype=np.float64).T
    if not np.all(np.isfinite(centroids)) or np.any(
        (centroids < low) | (centroids > high)
    ):
        return None
    return centroids


def cached_centroids(
    n: int, ranges: Sequence[tuple[float, float]], samples: int, seed: int
) -> np.ndarray:
    """The ``(n, len(ranges))`` centroids ``ribs.archives.k_means_centroids`` gives
    for these arguments: read from the cache when a verified file is there, else
    computed and stored."""
    from ribs.archives import k_means_centroids

    folder = cache_folder()
    path = None
    if folder is not None:
        path = folder / f"{_key(n, ranges, samples, seed)}.npz"
        shared = _untrusted([folder.parent, folder, path])
        if shared is not None:
            _warn_untrusted(shared)
            path = None
    if path is not None and path.is_file():
        found = _verified(path, n, ranges)
        if found is not None:
            return found
    centroids, _ = k_means_centroids(
        centroids=n, ranges=ranges, samples=samples, dtype=np.float64, seed=seed
    )
    centroids = np.ascontiguousarray(centroids, dtype=np.float64)
    if path is not None:
        try:
            make_folder(path.parent)
            with atomic_path(path) as tmp, open(tmp, "wb") as handle:
                digest = hashlib.sha256(centroids.tobytes()).hexdigest()
                np.savez(handle, centroids=centroids, sha256=np.array(digest))
        except (OSError, ValueError):  # a read-only or odd cache folder: no cache
            pass
    return centroids
