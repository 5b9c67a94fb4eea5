"""Shared fixtures: one real Ray for the whole session, started on demand; Chromium,
launched once; finished runs that many tests only read, built once."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

REPOSITORY = Path(__file__).resolve().parents[1]


def _temporary_folder_in(variable: str, folder: Path):
    """Sets the environment ``variable`` to ``folder`` (also for the ``lfbd``
    subprocesses the tests start) until the session ends."""
    previous = os.environ.get(variable)
    os.environ[variable] = str(folder)
    yield folder
    if previous is None:
        os.environ.pop(variable, None)
    else:
        os.environ[variable] = previous


@pytest.fixture(scope="session", autouse=True)
def checkpoint_key_folder(tmp_path_factory):
    """Checkpoint-signing keys of the tests live in a temporary config folder, never
    in the user's own."""
    yield from _temporary_folder_in(
        "LFBD_CONFIG_DIR", tmp_path_factory.mktemp("lfbd-config")
    )


@pytest.fixture(scope="session", autouse=True)
def centroid_cache_folder(tmp_path_factory):
    """Cached CVT centroids of the tests live in a temporary folder, never in the
    user's ``~/.cache``; the pytest-xdist workers share one (its writes are atomic),
    so each set of centroids is drawn once per session."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):  # basetemp/popen-gw0: above is shared
        root = root.parent
    folder = root / "lfbd-cache"
    folder.mkdir(exist_ok=True)
    yield from _temporary_folder_in("LFBD_CACHE_DIR", folder)


#: The shared finished run's budget (``planning-lower``).
FINISHED_RUN = ["evaluations=1500", "initial_samples=1000", "batch_size=500"]


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory) -> Path:
    """A small finished planning run folder (``planning-lower``, 1500 evaluations,
    plots and analysis included), built once a session (per xdist worker) for the
    tests that only read it. A test that changes a run folder, or writes into one
    (a search, an export to its default place), works on a copy:
    `tests.helpers.copy_run`."""
    import lfbd

    out = tmp_path_factory.mktemp("finished") / "run"
    lfbd.run("planning-lower", overrides=FINISHED_RUN, out=out, progress=False)
    return out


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


def _chromium() -> str | None:
    for name in (os.environ.get("LFBD_CHROMIUM"), "chromium", "chromium-browser"):
        if name and (found := shutil.which(name)):
            return found
    return None


@pytest.fixture(scope="session")
def browser():
    """Debian's Chromium driven by playwright (the docs site and the run report);
    CI sets ``LFBD_REQUIRE_BROWSER=1``, so a missing browser fails there."""
    chromium = _chromium()
    if chromium is None:
        message = "no Chromium: apt-get install chromium (or set LFBD_CHROMIUM)"
        if os.environ.get("LFBD_REQUIRE_BROWSER"):
            pytest.fail(message)
        pytest.skip(message)
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium)
        yield browser
        browser.close()
