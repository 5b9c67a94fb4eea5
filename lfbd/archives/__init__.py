"""Archives: ribs archives, plus the sparse :class:`HashedArchive`.

.. autosummary::

    HashedArchive
    hashed
    grid
    cvt
"""

from lfbd.archives._factories import cvt, grid, hashed
from lfbd.archives._hashed_archive import HashedArchive

__all__ = ["HashedArchive", "cvt", "grid", "hashed"]
