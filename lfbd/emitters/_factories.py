"""Emitter factories: ribs emitters built from a config section.

Each factory is what an ``lfbd.emitters`` entry point names. The run loop calls it
as ``factory(archive, bounds=..., batch_size=..., seed=..., **user_kwargs)`` where
``bounds`` is the environment's ``(param_dim, 2)`` parameter bounds. A third-party
emitter plugin is a callable with the same signature returning a
`ribs.emitters.EmitterBase`.

The uniform initial population of the paper (Alg. 2, lines 3-10) is drawn by the
run loop for every emitter alike (``initial_samples``), so the emitters here only
ever mutate elites.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field
from ribs.archives import ArchiveBase
from ribs.emitters import EvolutionStrategyEmitter, GaussianEmitter, IsoLineEmitter

from lfbd.registry._constraints import PositiveFinite


def _centre(bounds: np.ndarray) -> np.ndarray:
    """``(param_dim,)`` centre of ``(param_dim, 2)`` bounds."""
    return np.asarray(bounds, dtype=np.float64).mean(axis=1)


def _ribs_bounds(bounds: np.ndarray) -> list[tuple[float, float]]:
    """``(param_dim, 2)`` bounds as the list of (low, high) pairs ribs takes."""
    return [(float(low), float(high)) for low, high in np.asarray(bounds)]


def gaussian(
    archive: ArchiveBase,
    *,
    bounds: np.ndarray,
    batch_size: int,
    seed: int | None = None,
    sigma: PositiveFinite | list[PositiveFinite] = 0.5,
) -> GaussianEmitter:
    """The paper's mutation: Gaussian noise (std ``sigma``) on uniformly chosen elites,
    clipped to the parameter bounds (`ribs.emitters.GaussianEmitter`)."""
    return GaussianEmitter(
        archive,
        sigma=sigma,
        x0=_centre(bounds),
        bounds=_ribs_bounds(bounds),
        batch_size=batch_size,
        seed=seed,
    )


def iso_line(
    archive: ArchiveBase,
    *,
    bounds: np.ndarray,
    batch_size: int,
    seed: int | None = None,
    iso_sigma: PositiveFinite = 0.1,
    line_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.2,
) -> IsoLineEmitter:
    """Iso+line-DD variation (Vassiliades & Mouret 2018).

    An `IsoLineEmitter`.
    """
    return IsoLineEmitter(
        archive,
        iso_sigma=iso_sigma,
        line_sigma=line_sigma,
        x0=_centre(bounds),
        bounds=_ribs_bounds(bounds),
        batch_size=batch_size,
        seed=seed,
    )


def cma_me(
    archive: ArchiveBase,
    *,
    bounds: np.ndarray,
    batch_size: int,
    seed: int | None = None,
    sigma0: PositiveFinite = 0.5,
    ranker: str = "2imp",
    selection_rule: Literal["mu", "filter"] = "filter",
    restart_rule: Literal["no_improvement", "basic"] | int = "no_improvement",
    es: str = "cma_es",
) -> EvolutionStrategyEmitter:
    """CMA-ME (Fontaine et al. 2020).

    An `EvolutionStrategyEmitter`.
    """
    return EvolutionStrategyEmitter(
        archive,
        x0=_centre(bounds),
        sigma0=sigma0,
        ranker=ranker,
        selection_rule=selection_rule,
        restart_rule=restart_rule,
        es=es,
        bounds=_ribs_bounds(bounds),
        batch_size=batch_size,
        seed=seed,
    )
