"""The conformance check of an emitter factory: ``ask`` within the bounds.

[`emitter_factory_checks()`][lfbd.testing.emitter_factory_checks] lists it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from lfbd.testing._base import Check, require, run_all
from lfbd.testing.archives import CHECK_FIELDS, CHECK_SPACE, factory_label


def check_ask_within_bounds(factory: Callable[..., Any]) -> None:
    """``ask`` returns ``(batch_size, param_dim)`` solutions within the bounds once
    the archive holds elites."""
    from lfbd.archives import hashed

    archive = hashed(
        solution_dim=3, measure_space=CHECK_SPACE, extra_fields=CHECK_FIELDS, seed=0
    )
    archive.add(
        np.full((2, 3), 0.5),
        [1.0, 2.0],
        [[1, 1], [2, 2]],
        valid=[True, True],
        log_likelihood=[0.0, 0.0],
    )
    bounds = np.array([[0.0, 1.0]] * 3)
    emitter = factory(archive, bounds=bounds, batch_size=8, seed=0)
    asked = np.asarray(emitter.ask())
    require(asked.shape == (8, 3), f"ask returned shape {asked.shape}, not (8, 3).")
    require(
        bool(np.all((asked >= 0.0) & (asked <= 1.0))),
        "ask returned solutions outside the bounds it was given.",
    )


def emitter_factory_checks(
    factory: Callable[..., Any], *, label: str | None = None
) -> list[Check]:
    """The checks of an emitter factory: ``ask`` returns ``(batch_size, param_dim)``
    solutions within the bounds once the archive holds elites."""
    return [
        Check(
            factory_label(factory, label),
            "ask_within_bounds",
            functools.partial(check_ask_within_bounds, factory),
        )
    ]


def check_emitter_factory(factory: Callable[..., Any], **kwargs) -> None:
    """Runs [`emitter_factory_checks()`][lfbd.testing.emitter_factory_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    run_all(emitter_factory_checks(factory, **kwargs))
