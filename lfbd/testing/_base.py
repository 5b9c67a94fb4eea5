"""What every conformance check shares: `Check`, `ConformanceError`, the helpers."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfbd.envs import Rollouts
from lfbd.errors import LfbdError


class ConformanceError(LfbdError, AssertionError):
    """A plugin breaks a promise of its interface; the message says which and how
    to fix it."""


@dataclass(frozen=True)
class Check:
    """One named check of one plugin; call it to run it.

    Attributes:
        plugin: What is checked, for messages and test ids.
        name: The promise checked, e.g. ``"batch_split_invariance"``.
        run: Raises [`ConformanceError`][lfbd.testing.ConformanceError] when the promise
            is broken.
    """

    plugin: str
    name: str
    run: Callable[[], None]

    def __call__(self) -> None:
        try:
            self.run()
        except ConformanceError as error:
            raise ConformanceError(f"{self.plugin} [{self.name}]: {error}") from None

    @property
    def id(self) -> str:
        return f"{self.plugin}-{self.name}"


def bind(
    label: str, functions: Iterable[Callable[[Any], None]], subject: Any
) -> list[Check]:
    """One `Check` per ``check_<promise>`` function, each called with ``subject``
    and named for its promise."""
    return [
        Check(label, f.__name__.removeprefix("check_"), functools.partial(f, subject))
        for f in functions
    ]


def run_all(checks: Sequence[Check]) -> None:
    """Runs ``checks`` in order; the first broken one raises."""
    for check in checks:
        check()


def require(condition: bool, message: str) -> None:
    """Raises [`ConformanceError`][lfbd.testing.ConformanceError] with ``message``
    unless ``condition``."""
    if not condition:
        raise ConformanceError(message)


def same_rollouts(a: Rollouts, b: Rollouts) -> bool:
    """Whether two rollout batches hold the same states, rewards and validity."""
    return (
        np.array_equal(a.states.offsets, b.states.offsets)
        and np.array_equal(a.states.states, b.states.states)
        and np.array_equal(a.reward, b.reward)
        and np.array_equal(a.valid, b.valid)
    )


def parametrize_with_checks(check_lists: Sequence[list[Check]]):
    """A ``pytest.mark.parametrize("check", ...)`` over every check of the given
    lists (from the ``*_checks`` functions), with readable ids."""
    import pytest

    checks = [check for group in check_lists for check in group]
    return pytest.mark.parametrize("check", checks, ids=[c.id for c in checks])
