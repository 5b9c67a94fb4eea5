"""Emitters: factories of ribs emitters by registry name.

.. autosummary::

    gaussian
    iso_line
    cma_me
"""

from lfbd.emitters._factories import cma_me, gaussian, iso_line

__all__ = ["cma_me", "gaussian", "iso_line"]
