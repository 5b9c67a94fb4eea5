"""Emitters: factories of ribs emitters by registry name.

- [`gaussian`][lfbd.emitters.gaussian]: The paper's mutation: Gaussian noise (std
  ``sigma``) on uniformly chosen elites, clipped to the parameter bounds
  (`GaussianEmitter`).
- [`iso_line`][lfbd.emitters.iso_line]: Iso+line-DD variation (Vassiliades & Mouret
  2018).
- [`cma_me`][lfbd.emitters.cma_me]: CMA-ME (Fontaine et al. 2020).
"""

from lfbd.emitters._factories import cma_me, gaussian, iso_line

__all__ = ["cma_me", "gaussian", "iso_line"]
