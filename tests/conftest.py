"""Shared fixtures: one real Ray for the whole session, started on demand."""

from __future__ import annotations

from pathlib import Path

import pytest

REPOSITORY = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def ray_session():
    """A local Ray with 2 CPUs, shut down when the session ends.

    Workers get the repository on ``PYTHONPATH`` so that ``tests.helpers``
    environments can be built from their ``"tests.helpers:Class"`` spec.
    """
    pytest.importorskip("ray")
    from lfbd.evaluators import init_local_ray

    ray = init_local_ray(2, pythonpath=[REPOSITORY])
    yield ray
    ray.shutdown()
