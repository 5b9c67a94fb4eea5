"""Archives: ribs archives, plus the sparse
[`HashedArchive`][lfbd.archives.HashedArchive].

- [`HashedArchive`][lfbd.archives.HashedArchive]: An unbounded archive with one cell per
  exact (discrete) measure vector.
- [`hashed`][lfbd.archives.hashed]: A `HashedArchive`: one cell per exact discrete code.
- [`grid`][lfbd.archives.grid]: A `GridArchive` over the measure space.
- [`cvt`][lfbd.archives.cvt]: A `CVTArchive` over the measure space's bounding box.
"""

from lfbd.archives._factories import cvt, grid, hashed
from lfbd.archives._hashed_archive import HashedArchive

__all__ = ["HashedArchive", "cvt", "grid", "hashed"]
