"""Writing ``.npz`` files, deflating only the members that deflating shrinks.

``np.savez_compressed`` deflates every member. An archive's policy parameters are
floats the emitters drew, and deflate shrinks them by 8 %, at most of the write's
time: 11 of the 12 s of writing a highway run's 113 854 × 201 solutions.
[`save_npz()`][lfbd.utils._npz.save_npz] deflates a member only when a sample of it
shrinks below `DEFLATE_BELOW` of its size and stores the others as they are; the
file is an ordinary ``.npz`` that ``np.load`` reads member by member either way.
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Mapping
from typing import IO, Any

import numpy as np
from numpy.lib import format as npy_format

__all__ = ["DEFLATE_BELOW", "save_npz"]

#: A member is deflated when its sample deflates to less than this share of its size.
DEFLATE_BELOW = 0.8
#: Bytes of a member's start that decide (deflated at the fastest level to decide).
_SAMPLE_BYTES = 1 << 16


def save_npz(file: IO[bytes], arrays: Mapping[str, Any]) -> None:
    """Writes ``arrays`` (name -> array) to the open binary ``file`` as an ``.npz``
    file: ``name.npy`` members, those that deflate well deflated (as
    ``np.savez_compressed`` does), the others stored. No pickled objects: an object
    array raises ``ValueError``. Members carry a fixed date, so the same arrays
    give the same bytes."""
    with zipfile.ZipFile(file, mode="w", allowZip64=True) as archive:
        for name, value in arrays.items():
            array = np.asanyarray(value)
            member = zipfile.ZipInfo(f"{name}.npy")
            member.compress_type = (
                zipfile.ZIP_DEFLATED if _deflates(array) else zipfile.ZIP_STORED
            )
            with archive.open(member, mode="w", force_zip64=True) as handle:
                npy_format.write_array(handle, array, allow_pickle=False)


def _deflates(array: np.ndarray) -> bool:
    """Whether the first `_SAMPLE_BYTES` of ``array`` deflate below
    `DEFLATE_BELOW` of their size."""
    if array.dtype.hasobject:
        return True  # write_array refuses it with its own message
    count = _SAMPLE_BYTES // max(array.dtype.itemsize, 1) + 1
    sample = np.ascontiguousarray(array.reshape(-1)[:count]).tobytes()
    return len(sample) < 512 or len(zlib.compress(sample, 1)) < DEFLATE_BELOW * len(
        sample
    )
