"""The conformance check of a callback: its hooks survive a small real run.

[`callback_checks()`][lfbd.testing.callback_checks] lists it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from lfbd.registry import _plugins as plugins
from lfbd.testing._base import Check, require, run_all

_NAME = "lfbd-testing-callback"


def check_hooks_in_a_run(callback_factory: Callable[[], Any]) -> None:
    """The callback ``callback_factory()`` builds is a
    [`Callback`][lfbd.callbacks.Callback] and survives a run of ``planning-lower``
    (its hooks called with the run and each record)."""
    from lfbd._runner import run
    from lfbd.callbacks import Callback

    callback = callback_factory()
    require(isinstance(callback, Callback), "must be an lfbd.callbacks.Callback.")
    plugins.register("callbacks", _NAME, lambda: callback, overwrite=True)
    try:
        run(
            "planning-lower",
            overrides=[
                "evaluations=1000",
                "initial_samples=500",
                "batch_size=500",
                f"callbacks=[{{name: {_NAME}}}]",
                "analysis=false",
            ],
            save=False,
            progress=False,
        )
    finally:
        plugins.unregister("callbacks", _NAME)


def callback_checks(
    callback_factory: Callable[[], Any], *, label: str | None = None
) -> list[Check]:
    """The checks of a callback: built by ``callback_factory()``, it survives a small
    real run (its hooks called with the run and each record)."""
    label = str(label or getattr(callback_factory, "__name__", "callback"))
    run = functools.partial(check_hooks_in_a_run, callback_factory)
    return [Check(label, "hooks_in_a_run", run)]


def check_callback(callback_factory: Callable[[], Any], **kwargs) -> None:
    """Runs [`callback_checks()`][lfbd.testing.callback_checks]; raises
    [`ConformanceError`][lfbd.testing.ConformanceError]."""
    run_all(callback_checks(callback_factory, **kwargs))
