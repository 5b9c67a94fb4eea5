"""The conformance checks of an archive factory, one ``check_<promise>`` function each.

Each takes the factory, called as lfbd calls it (`make_archive()`: 2-D discrete codes in
``[0, 9]``, 3 parameters, the ``valid`` and ``log_likelihood`` fields), and raises
[`ConformanceError`][lfbd.testing.ConformanceError] when the promise is broken.
[`archive_factory_checks()`][lfbd.testing.archive_factory_checks] lists them.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import Any

import numpy as np

from lfbd.measure_space import MeasureSpace
from lfbd.testing._base import Check, ConformanceError, bind, require, run_all

#: The measure space the checks build archives for: 2-D codes in ``[0, 9]``.
CHECK_SPACE = MeasureSpace(
    low=np.zeros(2), high=np.full(2, 9.0), discrete=True, n_codes=100
)
#: The extra fields the checks build archives with.
CHECK_FIELDS: dict[str, Any] = {
    "valid": ((), np.bool_),
    "log_likelihood": ((), np.float64),
}

ArchiveFactory = Callable[..., Any]


def make_archive(factory: ArchiveFactory):
    """An archive from ``factory``, called as lfbd calls it."""
    return factory(
        solution_dim=3,
        measure_space=CHECK_SPACE,
        extra_fields=CHECK_FIELDS,
        qd_score_offset=0.0,
        seed=0,
    )


def _batch(codes: list[list[int]], objective: list[float]) -> dict[str, np.ndarray]:
    """An ``add`` batch of ``len(codes)`` elites."""
    n = len(codes)
    return {
        "solution": np.zeros((n, 3)),
        "objective": np.asarray(objective, dtype=np.float64),
        "measures": np.asarray(codes, dtype=np.float64),
        "valid": np.ones(n, bool),
        "log_likelihood": np.zeros(n),
    }


def check_is_ribs_archive(factory: ArchiveFactory) -> None:
    from ribs.archives import ArchiveBase

    require(
        isinstance(make_archive(factory), ArchiveBase),
        "must return a ribs ArchiveBase.",
    )


def check_add_and_retrieve(factory: ArchiveFactory) -> None:
    archive = make_archive(factory)
    archive.add(**_batch([[1, 1], [2, 2], [1, 1]], [1.0, 2.0, 3.0]))
    occupied, data = archive.retrieve([[1, 1], [2, 2]])
    require(bool(np.all(occupied)), "added elites are not retrieved.")
    require(
        data["objective"].tolist() == [3.0, 2.0], "each cell must keep its best elite."
    )


def check_failed_add_changes_nothing(factory: ArchiveFactory) -> None:
    archive = make_archive(factory)
    archive.add(**_batch([[1, 1]], [1.0]))
    before = len(archive)
    broken = _batch([[4, 4], [5, 5]], [1.0, 2.0])
    del broken["valid"]
    with contextlib.suppress(Exception):  # whatever the archive raises
        archive.add(**broken)
    require(len(archive) == before, "a failed add must not add elites.")
    occupied, _ = archive.retrieve([[4, 4], [5, 5]])
    require(not np.any(occupied), "a failed add must leave no elite behind.")


def check_clear_during_iteration_raises(factory: ArchiveFactory) -> None:
    archive = make_archive(factory)
    archive.add(**_batch([[1, 1], [2, 2]], [1.0, 2.0]))
    try:
        for _ in archive:
            archive.clear()
    except RuntimeError:
        return
    raise ConformanceError(
        "clear() during an iteration over the archive must raise RuntimeError, "
        "as ribs' archives do."
    )


def check_index_of_single(factory: ArchiveFactory) -> None:
    archive = make_archive(factory)
    archive.add(**_batch([[3, 4]], [1.0]))
    require(
        int(archive.index_of_single([3, 4])) == int(archive.index_of([[3, 4]])[0]),
        "index_of_single must agree with index_of.",
    )


_CHECKS = (
    check_is_ribs_archive,
    check_add_and_retrieve,
    check_failed_add_changes_nothing,
    check_clear_during_iteration_raises,
    check_index_of_single,
)


def factory_label(factory: Callable[..., Any], label: str | None) -> str:
    """``label``, or the factory's name."""
    return str(label or getattr(factory, "__name__", type(factory).__name__))


def archive_factory_checks(
    factory: ArchiveFactory, *, label: str | None = None
) -> list[Check]:
    """The checks of an archive factory, called as lfbd calls it (2-D discrete codes
    in ``[0, 9]``, 3 parameters, the ``valid`` and ``log_likelihood`` fields)."""
    label = factory_label(factory, label)
    return bind(label, _CHECKS, factory)


def check_archive_factory(factory: ArchiveFactory, **kwargs) -> None:
    """Runs [`archive_factory_checks()`][lfbd.testing.archive_factory_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    run_all(archive_factory_checks(factory, **kwargs))
