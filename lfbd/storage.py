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

from lfbd import plugins
from lfbd.atomic import atomic_path
from lfbd.measure_space import MeasureSpace
from lfbd.safe_read import check_npz, parse_json

__all__ = ["FORMAT_VERSION", "load_archive", "read_header", "save_archive"]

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
    """Writes ``archive`` to ``path`` atomically ([`lfbd.atomic`][lfbd.atomic])."""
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
        np.savez_compressed(handle, **arrays)


def read_header(path: str | Path) -> dict[str, Any]:
    """The JSON header of an archive file.

    Raises:
        ValueError: The file is not an lfbd archive or has an unknown format version.
    """
    check_npz(path)
    with np.load(path, allow_pickle=False) as npz:
        if "header" not in npz:
            raise ValueError(f"{str(path)!r} is not an lfbd archive (no header).")
        header = parse_json(str(npz["header"]), path)
    if not isinstance(header, dict):
        raise ValueError(
            f"{str(path)!r} is not an lfbd archive (its header is no mapping)."
        )
    if header.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{str(path)!r} has archive format version "
            f"{header.get('format_version')!r}; this lfbd reads {FORMAT_VERSION}."
        )
    return header


def load_archive(path: str | Path) -> ArchiveBase:
    """Rebuilds the archive saved at ``path`` with the same cells and elites.

    The header's ``archive_type`` must be a registered archive name: a file never
    makes lfbd import or call anything else.
    """
    header = read_header(path)
    archive_type = header.get("archive_type")
    if not isinstance(archive_type, str) or archive_type not in plugins.available(
        "archives"
    ):
        # Never an import target from a file: a header could name any callable.
        raise ValueError(
            f"{str(path)!r} names archive type {archive_type!r}, which is not a "
            "registered archive."
        )
    factory = plugins.load("archives", archive_type)
    kwargs = header.get("archive_kwargs")
    if not isinstance(kwargs, dict):
        raise ValueError(f"{str(path)!r}: its header's archive_kwargs are no mapping.")
    # The checks of a config section (the factories' memory guards hold whatever
    # the kwargs say).
    where = f"{path} archive_kwargs"
    plugins.check_kwargs("archives", archive_type, factory, kwargs, where=where)
    kwargs = dict(kwargs)
    accepted, _, _ = plugins.plugin_parameters(factory)
    with np.load(path, allow_pickle=False) as npz:
        fields = {
            key.removeprefix("field/"): npz[key]
            for key in npz.files
            if key.startswith("field/")
        }
        if "centroids" in npz.files:
            kwargs["centroids"] = npz["centroids"]
        elif "centroids" in accepted:  # never the k-means of a header's samples
            raise ValueError(
                f"{str(path)!r} holds a {archive_type!r} archive without its centroids."
            )
    archive = factory(
        solution_dim=header["solution_dim"],
        measure_space=_measure_space_from_json(header["measure_space"]),
        extra_fields={
            name: (tuple(shape), np.dtype(dtype))
            for name, (shape, dtype) in header["extra_fields"].items()
        },
        qd_score_offset=header["qd_score_offset"],
        seed=None,
        **kwargs,
    )
    order = np.argsort(fields.pop("index"), kind="stable")
    if len(order):
        archive.add(**{name: arr[order] for name, arr in fields.items()})
    return archive
