"""Provides HashedArchive, a sparse MAP-Elites archive keyed by exact codes."""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike
from numpy_groupies import aggregate_nb

# ribs internals, used so that this archive validates its inputs and fills unused
# cells exactly as ribs' own archives do. They are not public API: the project pins
# ribs==0.12.* (pyproject.toml) and tests/archives compares this archive with
# GridArchive on every release we move to.
from ribs._utils import check_batch_shape, check_finite, check_shape, validate_batch
from ribs.archives import ArchiveBase, ArchiveDataFrame, ArchiveStats, ArrayStore
from ribs.archives._utils import fill_sentinel_values
from ribs.typing import BatchData, FieldDesc, Int, SingleData

#: numpy_groupies' numba ``aggregate`` (its stubs allow None when numba is absent;
#: numba is one of lfbd's dependencies).
aggregate: Any = aggregate_nb


def _mixed_radix_strides(
    low: np.ndarray, high: np.ndarray, measure_dim: int
) -> np.ndarray:
    """``(measure_dim,)`` int64 place values packing a code into one integer."""
    if low.shape != (measure_dim,) or high.shape != (measure_dim,):
        raise ValueError(
            f"lower_bounds and upper_bounds must have {measure_dim} entries, got "
            f"{low.shape} and {high.shape}."
        )
    if (
        np.any(low != np.rint(low))
        or np.any(high != np.rint(high))
        or np.any(low > high)
    ):
        raise ValueError(
            f"The bounds of a hashed archive must be integers with low <= high, got "
            f"{low.tolist()} and {high.tolist()}."
        )
    radix = (high - low + 1).astype(object)  # Python ints: no overflow
    total = 1
    strides = []
    for r in radix:
        strides.append(total)
        total *= int(r)
    if total > np.iinfo(np.int64).max:
        raise ValueError(
            f"A hashed archive over these bounds has {total:.3g} possible codes, more "
            "than an int64 key can number; narrow the bounds."
        )
    return np.array(strides, dtype=np.int64)


@dataclass(frozen=True)
class _KeyIndex:
    """The cell index of each known int64 key, looked up by binary search.

    Keys are kept in two sorted parts: ``main``, and ``recent``, the keys added
    since ``main`` was last rebuilt. A batch's new keys go into ``recent`` (a copy
    of its size), and ``recent`` is merged into ``main`` when it grows past a
    sixteenth of it, so adding keys costs, per batch, a sixteenth of the archive
    rather than all of it: a sorted array rewritten whole for every batch made a
    10^7-evaluation run's cell lookups grow with the square of the archive.
    Immutable: an update returns a new index, so keeping a reference is a snapshot.
    """

    main_keys: np.ndarray
    main_cells: np.ndarray
    recent_keys: np.ndarray
    recent_cells: np.ndarray

    @classmethod
    def empty(cls) -> _KeyIndex:
        none = np.empty(0, dtype=np.int64)
        return cls(none, none, none, none)

    def __len__(self) -> int:
        return len(self.main_keys) + len(self.recent_keys)

    def find(self, keys: np.ndarray) -> np.ndarray:
        """``(n,)`` cell index of each of ``(n,)`` ``keys``, -1 where unknown."""
        cells = np.full(len(keys), -1, dtype=np.int64)
        for known, known_cells in (
            (self.main_keys, self.main_cells),
            (self.recent_keys, self.recent_cells),
        ):
            if not len(known):
                continue
            position = np.minimum(np.searchsorted(known, keys), len(known) - 1)
            hit = known[position] == keys
            cells[hit] = known_cells[position[hit]]
        return cells

    def with_new(self, keys: np.ndarray, cells: np.ndarray) -> _KeyIndex:
        """This index and ``(k,)`` sorted, unknown ``keys`` with their ``cells``."""
        at = np.searchsorted(self.recent_keys, keys)
        recent_keys = np.insert(self.recent_keys, at, keys)
        recent_cells = np.insert(self.recent_cells, at, cells)
        if len(recent_keys) <= max(4096, len(self.main_keys) // 16):
            return _KeyIndex(self.main_keys, self.main_cells, recent_keys, recent_cells)
        at = np.searchsorted(self.main_keys, recent_keys)
        none = np.empty(0, dtype=np.int64)
        return _KeyIndex(
            np.insert(self.main_keys, at, recent_keys),
            np.insert(self.main_cells, at, recent_cells),
            none,
            none,
        )


class HashedArchive(ArchiveBase):
    """An unbounded archive with one cell per exact (discrete) measure vector.

    A top-m code with K=20 and m=6 has K!/(K-m)! ≈ 2.8e7 possible values, almost
    all unreachable; a grid over it would pre-allocate every one of them. This
    archive instead creates a cell the first time a code is seen and grows its
    storage by doubling, so memory is proportional to the number of elites.

    Insertion follows `ribs.archives.GridArchive` with its default
    ``learning_rate`` and ``threshold_min`` (plain MAP-Elites): a solution enters a
    cell when the cell is empty or the solution's objective is higher than the
    elite's; within a batch only the best solution per cell is inserted, ties going
    to the first; ``status`` and ``value`` have GridArchive's meaning.

    Measures are discrete: every entry an integer within
    ``[lower_bounds, upper_bounds]``. Each measure vector is packed into one int64
    key (mixed radix), and cells are found with a binary search over the sorted keys
    (`_KeyIndex`), so a batch is looked up without a Python loop. The stored fields are
    ``solution``, ``objective``, ``measures``, ``index`` (cell index, in order of
    discovery) and any ``extra_fields``.

    Args:
        solution_dim: Dimensionality of the solution space.
        measure_dim: Dimensionality of the measure (code) space.
        n_cells: Number of codes the encoder can produce, used for ``coverage`` and
            ``norm_qd_score`` in `stats`; None leaves both NaN.
        lower_bounds: ``(measure_dim,)`` smallest value of each (integer) measure.
        upper_bounds: ``(measure_dim,)`` largest value of each measure.
        initial_capacity: Cells allocated up front; storage doubles when full.
        qd_score_offset: Subtracted from every objective in the QD score.
        seed: Seed of the generator used by
            [`sample_elites()`][lfbd.archives.HashedArchive.sample_elites].
        dtype: Float dtype of solutions, objectives and measures.
        extra_fields: ``{name: (shape, dtype)}`` of additional per-elite fields.

    Raises:
        ValueError: Invalid ``initial_capacity``, bounds that are not integers with
            low <= high, more possible codes than an int64 key can number, or a
            reserved name in ``extra_fields``.
    """

    def __init__(
        self,
        *,
        solution_dim: Int,
        measure_dim: Int,
        n_cells: Int | None = None,
        lower_bounds: ArrayLike,
        upper_bounds: ArrayLike,
        initial_capacity: Int = 1024,
        qd_score_offset: float = 0.0,
        seed: Int | None = None,
        dtype: type = np.float64,
        extra_fields: FieldDesc | None = None,
    ) -> None:
        ArchiveBase.__init__(
            self,
            solution_dim=solution_dim,
            objective_dim=(),
            measure_dim=measure_dim,
        )
        if initial_capacity < 1:
            raise ValueError(
                f"initial_capacity must be at least 1, got {initial_capacity}."
            )
        extra_fields = dict(extra_fields or {})
        reserved = {"solution", "objective", "measures", "index"}
        if reserved & extra_fields.keys():
            raise ValueError(
                f"The following names are not allowed in extra_fields: {reserved}"
            )
        self._rng = np.random.default_rng(seed)
        self._n_cells = None if n_cells is None else int(n_cells)
        self._lower_bounds: np.ndarray = np.asarray(lower_bounds, dtype=dtype).reshape(
            -1
        )
        self._upper_bounds: np.ndarray = np.asarray(upper_bounds, dtype=dtype).reshape(
            -1
        )
        self._strides = _mixed_radix_strides(
            self._lower_bounds, self._upper_bounds, int(measure_dim)
        )
        self._qd_score_offset: np.ndarray = np.asarray(qd_score_offset, dtype=dtype)
        self._initial_capacity = int(initial_capacity)
        self._store = ArrayStore(
            field_desc={
                "solution": (solution_dim, dtype),
                "objective": ((), dtype),
                "measures": (measure_dim, dtype),
                **extra_fields,
            },
            capacity=self._initial_capacity,
        )
        # The int64 key of each cell, and the cell index of each key.
        self._keys = _KeyIndex.empty()
        self._stats_reset()

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickles (a checkpoint), also one written before the key index had
        two parts (one sorted array of keys and one of cells)."""
        if "_sorted_keys" in state:
            keys, cells = state.pop("_sorted_keys"), state.pop("_sorted_cells")
            state["_keys"] = _KeyIndex(keys, cells, keys[:0], cells[:0])
        self.__dict__.update(state)

    ## Properties ##

    @property
    def field_list(self) -> list[str]:
        return self._store.field_list_with_index

    @property
    def dtypes(self) -> dict[str, np.dtype]:
        return self._store.dtypes_with_index

    @property
    def stats(self) -> ArchiveStats:
        return self._stats

    @property
    def empty(self) -> bool:
        return len(self._store) == 0

    @property
    def best_elite(self) -> SingleData | None:
        """The elite with the highest objective, or None when empty."""
        return self._best_elite

    @property
    def cells(self) -> Int | None:
        """Number of possible codes (``n_cells``), or None when unknown."""
        return self._n_cells

    @property
    def capacity(self) -> Int:
        """Cells currently allocated (doubles when full)."""
        return self._store.capacity

    @property
    def lower_bounds(self) -> np.ndarray:
        """``(measure_dim,)`` smallest measure values."""
        return self._lower_bounds

    @property
    def upper_bounds(self) -> np.ndarray:
        """``(measure_dim,)`` largest measure values."""
        return self._upper_bounds

    @property
    def qd_score_offset(self) -> np.ndarray:
        """Subtracted from objective values when computing the QD score."""
        return self._qd_score_offset

    def __len__(self) -> int:
        return len(self._store)

    def __iter__(self) -> Iterator[SingleData]:
        return iter(self._store)

    ## Cell lookup ##

    def _pack(self, measures: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(n,)`` int64 keys and ``(n,)`` bool: which rows are valid codes."""
        offset = measures - self._lower_bounds
        representable = np.all(
            (offset == np.rint(offset))
            & (measures >= self._lower_bounds)
            & (measures <= self._upper_bounds),
            axis=1,
        )
        digits = np.where(representable[:, None], offset, 0).astype(np.int64)
        return digits @ self._strides, representable

    def index_of(self, measures: ArrayLike) -> np.ndarray:
        """``(n,)`` cell index of each measure row, -1 where no cell exists.

        Raises:
            ValueError: ``measures`` is not ``(n, measure_dim)`` or is not finite.
        """
        measures = np.asarray(measures, dtype=self.dtypes["measures"])
        check_batch_shape(measures, "measures", self.measure_dim, "measure_dim")
        check_finite(measures, "measures")
        keys, representable = self._pack(measures)
        return np.where(representable, self._keys.find(keys), -1)

    def index_of_single(self, measures: ArrayLike) -> Int:
        """Cell index of one ``(measure_dim,)`` code, -1 when it has no cell; see
        [`index_of()`][lfbd.archives.HashedArchive.index_of].

        Raises:
            ValueError: ``measures`` is not ``(measure_dim,)`` or is not finite.
        """
        measures = np.asarray(measures, dtype=self.dtypes["measures"])
        check_shape(measures, "measures", self.measure_dim, "measure_dim")
        check_finite(measures, "measures")
        return int(self.index_of(measures[None])[0])

    def _index_of_or_new(self, measures: np.ndarray) -> np.ndarray:
        """Like [`index_of()`][lfbd.archives.HashedArchive.index_of], creating cells
        (and storage) for unseen codes.

        Raises:
            ValueError: A measure is not an integer within the bounds.
        """
        keys, representable = self._pack(measures)
        if not np.all(representable):
            row = int(np.flatnonzero(~representable)[0])
            raise ValueError(
                f"measures[{row}] = {measures[row].tolist()} is not a code of this "
                "archive: every entry must be an integer between lower_bounds "
                f"{self._lower_bounds.tolist()} and upper_bounds "
                f"{self._upper_bounds.tolist()}."
            )
        unique, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        cells = self._keys.find(unique)
        new = np.flatnonzero(cells < 0)
        if len(new):
            # New cells are numbered in order of first appearance in the batch.
            by_appearance = new[np.argsort(first[new], kind="stable")]
            start = len(self._keys)
            cells[by_appearance] = np.arange(start, start + len(new))
            self._keys = self._keys.with_new(unique[new], cells[new])
            needed = len(self._keys)
            if needed > self._store.capacity:
                capacity = self._store.capacity
                while capacity < needed:
                    capacity *= 2
                self._store.resize(capacity)
        return cells[inverse.ravel()]

    ## Writing ##

    def _stats_reset(self) -> None:
        zero = np.asarray(0.0, dtype=self.dtypes["objective"])
        self._best_elite: SingleData | None = None
        self._objective_sum = zero
        self._stats = ArchiveStats(
            num_elites=0,
            # ribs keeps these as numpy scalars of the objective's dtype.
            coverage=cast(float, self._per_cell(0.0)),
            qd_score=cast(float, zero),
            norm_qd_score=cast(float, self._per_cell(0.0)),
            obj_max=None,
            obj_mean=None,
        )

    def _per_cell(self, value: float) -> np.ndarray:
        """``value / n_cells`` (NaN when the number of possible codes is unknown)."""
        dtype = self.dtypes["objective"]
        if self._n_cells is None:
            return np.asarray(np.nan, dtype=dtype)
        return np.asarray(value / self._n_cells, dtype=dtype)

    def _stats_update(self, objective_sum: np.ndarray, best_index: int) -> None:
        _, found = self._retrieve_cells([best_index])
        best = {name: arr[0] for name, arr in found.items()}
        obj_max = self._stats.obj_max
        if obj_max is None or best["objective"] > obj_max:
            self._best_elite = best
            obj_max = best["objective"]
        self._objective_sum = objective_sum
        size = len(self)
        objective_dtype = self.dtypes["objective"]
        qd_score = objective_sum - size * self._qd_score_offset
        self._stats = ArchiveStats(
            num_elites=size,
            coverage=cast(float, self._per_cell(size)),
            qd_score=cast(float, np.asarray(qd_score, dtype=objective_dtype)),
            norm_qd_score=cast(float, self._per_cell(qd_score)),
            obj_max=obj_max,
            obj_mean=cast(
                float, np.asarray(objective_sum / size, dtype=objective_dtype)
            ),
        )

    def add(
        self,
        solution: ArrayLike,
        objective: ArrayLike,
        measures: ArrayLike,
        **fields: ArrayLike,
    ) -> BatchData:
        """Inserts a batch of solutions; semantics of `GridArchive.add()`.

        Args:
            solution: ``(batch_size, solution_dim)`` solution parameters.
            objective: ``(batch_size,)`` objective values.
            measures: ``(batch_size, measure_dim)`` codes.
            fields: Extra fields, each with ``batch_size`` as first dimension.

        Returns:
            ``{"status": (batch_size,) int32, "value": (batch_size,)}``: status 0 not
            added, 1 improved an existing cell, 2 new cell (all relative to the
            archive before the batch); value is the objective minus the current
            elite's (the objective itself for new cells).

        Raises:
            ValueError: Wrong shapes, or non-finite objective or measures.
        """
        data = validate_batch(
            self,
            cast(
                BatchData,
                {
                    "solution": solution,
                    "objective": objective,
                    "measures": measures,
                    **fields,
                },
            ),
        )
        del solution, objective, measures, fields
        # An add that fails (a missing field, a bad value) leaves the archive as it
        # was: the cells it created go too. The key index is replaced, never
        # modified in place, so keeping a reference is a snapshot.
        keys = self._keys
        try:
            return self._insert(data)
        except BaseException:
            self._keys = keys
            raise

    def _insert(self, data: BatchData) -> BatchData:
        """The body of [`add()`][lfbd.archives.HashedArchive.add] on validated data."""
        indices = self._index_of_or_new(data["measures"])
        batch_size = len(indices)

        cur_occupied, cur_data = self._retrieve_cells(indices)
        cur_objective = np.where(cur_occupied, cur_data["objective"], 0.0)
        can_insert = ~cur_occupied | (data["objective"] > cur_data["objective"])
        status = np.zeros(batch_size, dtype=np.int32)
        status[can_insert & cur_occupied] = 1
        status[can_insert & ~cur_occupied] = 2
        add_info = {"status": status, "value": data["objective"] - cur_objective}
        if not np.any(can_insert):
            return add_info

        # Best candidate per cell; aggregate's argmax keeps the first on ties.
        candidates = np.flatnonzero(can_insert)
        argmax = aggregate(
            indices[candidates],
            data["objective"][candidates],
            func="argmax",
            fill_value=-1,
        )
        chosen = candidates[argmax[argmax != -1]]
        self._store.add(
            indices[chosen], {name: arr[chosen] for name, arr in data.items()}
        )

        objective_sum = self._objective_sum + np.sum(
            data["objective"][chosen] - cur_objective[chosen]
        )
        best_index = indices[chosen][np.argmax(data["objective"][chosen])]
        self._stats_update(objective_sum, int(best_index))
        return add_info

    def add_single(
        self,
        solution: ArrayLike,
        objective: ArrayLike,
        measures: ArrayLike,
        **fields: ArrayLike,
    ) -> SingleData:
        """Inserts one solution; see [`add()`][lfbd.archives.HashedArchive.add]."""
        info = self.add(
            np.asarray(solution)[None],
            np.asarray(objective)[None],
            np.asarray(measures)[None],
            **{name: np.asarray(arr)[None] for name, arr in fields.items()},
        )
        return {name: arr[0] for name, arr in info.items()}

    def clear(self) -> None:
        """Removes all elites and cells. An iteration over the archive that is
        running raises, as ribs' archives do (the store is cleared in place)."""
        self._store.clear()
        self._keys = _KeyIndex.empty()
        self._stats_reset()

    ## Reading ##

    def _retrieve_cells(self, cells: ArrayLike) -> tuple[np.ndarray, BatchData]:
        """``ArrayStore.retrieve`` with its result typed (ribs 0.12 types the data
        loosely): ``(occupied (n,), {field: (n, ...) array})``."""
        occupied, data = self._store.retrieve(cells)
        return np.asarray(occupied), cast(BatchData, data)

    def retrieve(self, measures: ArrayLike) -> tuple[np.ndarray, BatchData]:
        """Elites at a batch of codes; see `ArchiveBase.retrieve()`."""
        indices = self.index_of(measures)
        known = indices >= 0
        occupied, data = self._retrieve_cells(np.where(known, indices, 0))
        occupied &= known
        fill_sentinel_values(occupied, data)
        data["index"] = np.where(known, data["index"], -1)
        return occupied, data

    def retrieve_single(self, measures: ArrayLike) -> tuple[bool, SingleData]:
        """The elite at one code; see `ArchiveBase.retrieve_single()`."""
        occupied, data = self.retrieve(np.asarray(measures)[None])
        return bool(occupied[0]), {name: arr[0] for name, arr in data.items()}

    def data(  # type: ignore[override]  # ribs' overloads, one signature here
        self,
        fields: Collection[str] | str | None = None,
        return_type: Literal["dict", "tuple", "pandas"] | None = None,
    ) -> np.ndarray | BatchData | tuple[np.ndarray] | ArchiveDataFrame:
        """Data of all elites; see `ArchiveBase.data()`."""
        return self._store.data(fields, return_type)  # type: ignore[call-overload]

    def sample_elites(self, n: Int, replace: bool = True) -> BatchData:
        """``n`` elites drawn uniformly; see `ArchiveBase.sample_elites()`."""
        if self.empty:
            raise IndexError("No elements in archive.")
        if not replace and n > len(self._store):
            raise ValueError(
                "Cannot take a larger sample than the number of elites in the "
                "archive when 'replace=False'"
            )
        chosen = self._rng.choice(len(self._store), size=n, replace=replace)
        _, elites = self._retrieve_cells(self._store.occupied_list[chosen])
        return elites
