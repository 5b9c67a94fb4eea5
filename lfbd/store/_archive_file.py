"""Saving and loading archives as one ``.npz`` file, readable without lfbd.

Layout of ``archive.npz``:

- ``field/<name>``: one array per archive field (``solution``, ``objective``,
  ``measures``, ``index``, ``valid``, ``log_likelihood``, ...), one row per elite;
- ``header``: a JSON string with ``format_version``, ``archive_type`` (registry
  name), ``archive_kwargs``, ``encoder`` (registry name), ``solution_dim``,
  ``measure_space``, ``qd_score_offset`` and ``extra_fields``;
- ``centroids``: for CVT archives, the ``(n, measure_dim)`` centroids.

Plain numpy reads it: ``np.load(path)["field/objective"]``,
``json.loads(str(np.load(path)["header"]))``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from ribs.archives import ArchiveBase

from lfbd.errors import LfbdError
from lfbd.measure_space import MeasureSpace
from lfbd.registry import _plugins as plugins
from lfbd.utils._atomic import atomic_path
from lfbd.utils._npz import save_npz
from lfbd.utils._safe_read import UnsafeFileError, json_member, read_npz

#: Fields every elite stores besides solution, objective and measures:
#: ``rollout_seed`` is the seed its rollout ran with, so that re-simulating an elite
#: of a stochastic environment gives back the trajectory that was encoded.
EXTRA_FIELDS: dict[str, tuple[tuple[int, ...], Any]] = {
    "valid": ((), np.bool_),
    "log_likelihood": ((), np.float64),
    "rollout_seed": ((), np.uint64),
}

FORMAT_VERSION = 1


def _measure_space_to_json(space: MeasureSpace) -> dict[str, Any]:
    return {
        "low": space.low.tolist(),
        "high": space.high.tolist(),
        "discrete": bool(space.discrete),
        "n_codes": None if space.n_codes is None else int(space.n_codes),
    }


def _measure_space_from_json(raw: dict[str, Any]) -> MeasureSpace:
    return MeasureSpace(
        low=np.asarray(raw["low"], dtype=np.float64),
        high=np.asarray(raw["high"], dtype=np.float64),
        discrete=bool(raw["discrete"]),
        n_codes=raw["n_codes"],
    )


def save_archive(
    path: str | Path,
    archive: ArchiveBase,
    *,
    archive_type: str,
    archive_kwargs: dict[str, Any],
    encoder: str,
    measure_space: MeasureSpace,
    extra_fields: dict[str, tuple[tuple[int, ...], Any]],
    qd_score_offset: float,
) -> None:
    """Writes ``archive`` to ``path`` atomically ([`lfbd.utils`][lfbd.utils])."""
    path = Path(path)
    header = {
        "format_version": FORMAT_VERSION,
        "archive_type": archive_type,
        "archive_class": f"{type(archive).__module__}.{type(archive).__qualname__}",
        "archive_kwargs": archive_kwargs,
        "encoder": encoder,
        "solution_dim": int(np.prod(np.asarray(archive.solution_dim))),
        "measure_space": _measure_space_to_json(measure_space),
        "qd_score_offset": float(qd_score_offset),
        "extra_fields": {
            name: [list(shape), np.dtype(dtype).str]
            for name, (shape, dtype) in extra_fields.items()
        },
        "num_elites": len(archive),
    }
    arrays: dict[str, Any] = {
        f"field/{name}": arr for name, arr in archive.data().items()
    }
    arrays["header"] = np.array(json.dumps(header))
    centroids = getattr(archive, "centroids", None)
    if centroids is not None:
        arrays["centroids"] = np.asarray(centroids)
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        save_npz(handle, arrays)


class ArchiveFileError(LfbdError, ValueError):
    """A file is not a readable lfbd archive; the message names it and what is
    wrong."""


def _arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Every member of the archive file ``path`` (``allow_pickle=False``)."""
    try:
        return read_npz(path)
    except UnsafeFileError as error:
        raise ArchiveFileError(str(error)) from None


def read_header(path: str | Path) -> dict[str, Any]:
    """The JSON header of an archive file.

    Raises:
        ArchiveFileError: The file is not an lfbd archive or has an unknown format
            version.
    """
    return _header(path, _arrays(path))


def _header(path: str | Path, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    try:
        header = json_member(arrays, "header", path)
    except UnsafeFileError as error:
        raise ArchiveFileError(str(error)) from None
    if header is None:
        raise ArchiveFileError(f"{str(path)!r} is not an lfbd archive (no header).")
    if not isinstance(header, dict):
        raise ArchiveFileError(
            f"{str(path)!r} is not an lfbd archive (its header is no mapping)."
        )
    if header.get("format_version") != FORMAT_VERSION:
        raise ArchiveFileError(
            f"{str(path)!r} has archive format version "
            f"{header.get('format_version')!r}; this lfbd reads {FORMAT_VERSION}."
        )
    return header


#: The fields every archive file holds, one row per elite.
_FIELDS = ("solution", "objective", "measures", "index")


def load_archive(path: str | Path) -> ArchiveBase:
    """Rebuilds the archive saved at ``path`` with the same cells and elites.

    The header's ``archive_type`` must be a registered archive name: a file never
    makes lfbd import or call anything else. The header's other entries and the
    fields' shapes are checked before anything is built.

    Raises:
        ArchiveFileError: The file is damaged, names an unregistered archive, or
            its header or fields do not describe one archive; the message names the
            file.
    """
    arrays = _arrays(path)
    header = _header(path, arrays)
    archive_type = header.get("archive_type")
    if not isinstance(archive_type, str) or archive_type not in plugins.available(
        "archives"
    ):
        # Never an import target from a file: a header could name any callable.
        raise ArchiveFileError(
            f"{str(path)!r} names archive type {archive_type!r}, which is not a "
            "registered archive."
        )
    factory = plugins.load("archives", archive_type)
    kwargs = header.get("archive_kwargs")
    if not isinstance(kwargs, dict):
        raise ArchiveFileError(
            f"{str(path)!r}: its header's archive_kwargs are no mapping."
        )
    # The checks of a config section (the factories' memory guards hold whatever
    # the kwargs say).
    where = f"{path} archive_kwargs"
    plugins.check_kwargs("archives", archive_type, factory, kwargs, where=where)
    kwargs = dict(kwargs)
    accepted, _, _ = plugins.plugin_parameters(factory)
    fields = {
        key.removeprefix("field/"): value
        for key, value in arrays.items()
        if key.startswith("field/")
    }
    if "centroids" in arrays:
        kwargs["centroids"] = arrays["centroids"]
    elif "centroids" in accepted:  # never the k-means of a header's samples
        raise ArchiveFileError(
            f"{str(path)!r} holds a {archive_type!r} archive without its centroids."
        )
    try:
        extra_fields = {
            str(name): (tuple(int(n) for n in shape), np.dtype(str(dtype)))
            for name, (shape, dtype) in dict(header["extra_fields"]).items()
        }
        measure_space = _measure_space_from_json(header["measure_space"])
        solution_dim = int(header["solution_dim"])
        offset = float(header["qd_score_offset"])
    except (KeyError, TypeError, ValueError) as error:
        raise ArchiveFileError(
            f"{str(path)!r}: its header is damaged ({type(error).__name__}: {error})."
        ) from None
    _check_fields(path, fields, [*_FIELDS, *extra_fields])
    try:
        archive = factory(
            solution_dim=solution_dim,
            measure_space=measure_space,
            extra_fields=extra_fields,
            qd_score_offset=offset,
            seed=None,
            **kwargs,
        )
        order = np.argsort(fields.pop("index"), kind="stable")
        if len(order):
            archive.add(**{name: arr[order] for name, arr in fields.items()})
    except (TypeError, ValueError, IndexError) as error:
        raise ArchiveFileError(
            f"{str(path)!r} does not hold one archive's elites "
            f"({type(error).__name__}: {error})."
        ) from None
    return archive


def _check_fields(
    path: str | Path, fields: dict[str, np.ndarray], names: list[str]
) -> None:
    """Every field ``names`` lists is there, numeric, with one row per elite."""
    missing = [name for name in names if name not in fields]
    if missing:
        raise ArchiveFileError(f"{str(path)!r} has no field {missing[0]!r}.")
    rows = {name: len(fields[name]) if fields[name].ndim else -1 for name in fields}
    if len(set(rows.values())) != 1 or -1 in rows.values():
        raise ArchiveFileError(
            f"{str(path)!r}: its fields have different numbers of rows ({rows})."
        )
    for name, value in fields.items():
        if value.dtype.kind not in "biuf":
            raise ArchiveFileError(
                f"{str(path)!r}: field {name!r} is {value.dtype}, not numeric."
            )
    index = fields["index"]
    if index.ndim != 1 or index.dtype.kind not in "iu":
        raise ArchiveFileError(f"{str(path)!r}: field 'index' is no list of cells.")
