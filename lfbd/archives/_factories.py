"""Archive factories: build a ribs archive from an encoder's measure space.

Each factory is what an ``lfbd.archives`` entry point names. The run loop calls it
with keyword arguments ``solution_dim``, ``measure_space``, ``extra_fields``,
``qd_score_offset`` and ``seed``, plus the user's own keyword arguments from the
config's ``archive`` section. A third-party archive plugin is a callable with the
same signature that returns a `ribs.archives.ArchiveBase`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from ribs.archives import CVTArchive, GridArchive
from ribs.typing import FieldDesc

from lfbd.archives._centroid_cache import cached_centroids
from lfbd.archives._hashed_archive import HashedArchive
from lfbd.measure_space import MeasureSpace
from lfbd.utils._memory import available_memory

#: A grid with more cells than this is refused up front (see
#: [`grid()`][lfbd.archives.grid]).
DEFAULT_MAX_CELLS = 10_000_000


def hashed(
    *,
    solution_dim: int,
    measure_space: MeasureSpace,
    extra_fields: FieldDesc | None = None,
    qd_score_offset: float = 0.0,
    seed: int | None = None,
    initial_capacity: int = 1024,
) -> HashedArchive:
    """A [`HashedArchive`][lfbd.archives.HashedArchive]: one cell per exact discrete
    code.

    Raises:
        ValueError: The encoder's codes are continuous.
    """
    if not measure_space.discrete:
        raise ValueError(
            "The 'hashed' archive needs discrete codes, but this encoder's codes are "
            "continuous; use archive 'grid' or 'cvt'."
        )
    return HashedArchive(
        solution_dim=solution_dim,
        measure_dim=measure_space.dim,
        n_cells=measure_space.n_codes,
        lower_bounds=measure_space.low,
        upper_bounds=measure_space.high,
        initial_capacity=initial_capacity,
        qd_score_offset=qd_score_offset,
        seed=seed,
        extra_fields=extra_fields,
    )


def _bytes_per_cell(
    solution_dim: int, measure_dim: int, extra_fields: FieldDesc
) -> int:
    extra = sum(
        int(np.prod(np.asarray(shape, dtype=np.int64))) * np.dtype(dtype).itemsize
        for shape, dtype in extra_fields.values()
    )
    # solution, measures, objective, threshold (float64) + occupied + occupied_list
    return 8 * (solution_dim + measure_dim + 2) + extra + 1 + 4


def grid(
    *,
    solution_dim: int,
    measure_space: MeasureSpace,
    extra_fields: FieldDesc | None = None,
    qd_score_offset: float = 0.0,
    seed: int | None = None,
    resolution: int | Sequence[int] | None = None,
    max_cells: int = DEFAULT_MAX_CELLS,
) -> GridArchive:
    """A `ribs.archives.GridArchive` over the measure space.

    Args:
        resolution: Cells per dimension (an int for all, or one per dimension).
            Default for discrete codes: one cell per integer value; for continuous
            codes 10 per dimension.
        max_cells: Refuse grids with more cells than this.

    Raises:
        ValueError: The grid would have more than ``max_cells`` cells; the message
            gives the memory it would need.
    """
    extra_fields = dict(extra_fields or {})
    dim = measure_space.dim
    if resolution is None:
        dims = measure_space.values_per_dim if measure_space.discrete else [10] * dim
    elif isinstance(resolution, int):
        dims = [resolution] * dim
    else:
        dims = list(resolution)
    dims = [int(d) for d in dims]
    if len(dims) != dim or min(dims) < 1:
        raise ValueError(
            f"archive.resolution must be a positive int or {dim} positive ints, got "
            f"{resolution!r}."
        )
    cells = int(np.prod(dims, dtype=object))
    need = cells * _bytes_per_cell(solution_dim, dim, extra_fields)
    if cells > max_cells:
        raise ValueError(
            f"A grid archive over this {dim}-D code would pre-allocate {cells:.3g} "
            f"cells (about {need / 2**30:.1f} GiB); use archive 'hashed' (sparse) or "
            f"'cvt', or raise archive.max_cells above {max_cells}."
        )
    available = available_memory()
    if available is not None and need > available / 2:  # whatever max_cells says
        raise ValueError(
            f"A grid archive of {cells:.3g} cells needs about {need / 2**30:.1f} GiB, "
            f"more than half the {available / 2**30:.1f} GiB of memory available; "
            "use archive 'hashed' (sparse) or 'cvt', or a coarser resolution."
        )
    low, high = measure_space.low, measure_space.high
    if measure_space.discrete and resolution is None:
        # Centre every integer value in its own cell.
        low, high = low - 0.5, high + 0.5
    return GridArchive(
        solution_dim=solution_dim,
        dims=dims,
        ranges=list(zip(low.tolist(), high.tolist(), strict=True)),
        qd_score_offset=qd_score_offset,
        seed=seed,
        extra_fields=extra_fields,
    )


def cvt(
    *,
    solution_dim: int,
    measure_space: MeasureSpace,
    extra_fields: FieldDesc | None = None,
    qd_score_offset: float = 0.0,
    seed: int | None = None,
    centroids: int | Sequence[Sequence[float]] = 10_000,
    samples: int = 100_000,
) -> CVTArchive:
    """A `ribs.archives.CVTArchive` over the measure space's bounding box.

    Args:
        centroids: Number of centroids (drawn by k-means on ``samples`` uniform
            points), or a ``(n, measure_dim)`` array of centroids. With a seed, the
            k-means runs once per machine: its centroids are cached
            (`lfbd.archives._centroid_cache`), bit-identical to a fresh run's.
        samples: Uniform samples for the k-means.
    """
    chosen: int | np.ndarray
    if not isinstance(centroids, int):
        chosen = np.asarray(centroids, dtype=np.float64)
    elif seed is None:  # fresh random centroids each time: nothing to share
        chosen = centroids
    else:
        chosen = cached_centroids(centroids, measure_space.ranges, samples, seed)
    return CVTArchive(
        solution_dim=solution_dim,
        centroids=chosen,
        ranges=measure_space.ranges,
        samples=samples,
        qd_score_offset=qd_score_offset,
        seed=seed,
        extra_fields=dict(extra_fields or {}),
    )
