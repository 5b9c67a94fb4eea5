"""Test-only environments, importable by Ray workers as ``tests.helpers:Class``."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from lfbd.envs import PlanningEnvironment, Rollouts


def copy_run(source: Path, destination: Path) -> Path:
    """A copy of the run folder ``source`` at ``destination`` (without its lock
    file), for a test that changes a shared run; returns ``destination``."""
    shutil.copytree(source, destination, ignore=shutil.ignore_patterns(".lfbd.lock"))
    return destination


def archive_arrays(run) -> dict[str, np.ndarray]:
    """Every field of a run's archive, rows in cell-index order."""
    data = run.archive.data()
    order = np.argsort(data["index"])
    return {name: arr[order] for name, arr in data.items()}


def assert_same_archive(a, b) -> None:
    """Two runs hold the same archive: same cells, same elites, bit for bit."""
    a, b = archive_arrays(a), archive_arrays(b)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def _inside_ray_actor() -> bool:
    try:
        import ray
    except ImportError:
        return False
    return ray.is_initialized() and ray.get_runtime_context().get_actor_id() is not None


class CrashingPlanningEnvironment(PlanningEnvironment):
    """Planning whose worker process dies (``os._exit``) on the chunk that holds
    rollout ``crash_at`` of the run, while the file ``crash_marker`` exists.

    With ``crash_once`` the marker is removed before dying, so the re-run succeeds;
    otherwise every attempt dies. Never crashes outside a Ray actor.
    """

    def __init__(
        self, *, crash_marker: str, crash_at: int, crash_once: bool = True, **kwargs
    ) -> None:
        super().__init__(**kwargs)
        self.crash_marker = Path(crash_marker)
        self.crash_at = crash_at
        self.crash_once = crash_once

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        positions = None if seeds is None else np.asarray(seeds) & np.uint64(2**32 - 1)
        if (
            positions is not None
            and np.any(positions == self.crash_at)
            and self.crash_marker.exists()
            and _inside_ray_actor()
        ):
            if self.crash_once:
                self.crash_marker.unlink()
            os._exit(1)
        return super().evaluate(params, seeds)


class FailingPlanningEnvironment(PlanningEnvironment):
    """Planning whose rollouts raise once the run reaches rollout ``fail_at``."""

    def __init__(self, *, fail_at: int, **kwargs) -> None:
        super().__init__(**kwargs)
        self.fail_at = fail_at

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        positions = np.asarray(seeds) & np.uint64(2**32 - 1)
        if np.any(positions >= self.fail_at):
            raise RuntimeError("simulator exploded")
        return super().evaluate(params, seeds)


class DyingOnStartEnvironment(PlanningEnvironment):
    """Planning whose Ray actor process dies (``os._exit``) while it is built, or,
    with ``raise_instead``, whose constructor raises. Harmless outside an actor."""

    def __init__(self, *, raise_instead: bool = False, **kwargs) -> None:
        super().__init__(**kwargs)
        if _inside_ray_actor():
            if raise_instead:
                raise RuntimeError("no licence for this simulator")
            os._exit(1)


class SlowPlanningEnvironment(PlanningEnvironment):
    """Planning that takes at least ``delay_s`` per batch (a slow simulator), so that
    a test can act on a run while it goes on."""

    def __init__(self, *, delay_s: float = 0.2, **kwargs) -> None:
        super().__init__(**kwargs)
        self.delay_s = float(delay_s)

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        import time

        time.sleep(self.delay_s)
        return super().evaluate(params, seeds)


def one_line_exit_2(args, capsys, *needles) -> str:
    """Runs the CLI with ``args``; asserts exit code 2 and one ``lfbd: error:`` line
    on stderr holding every needle; returns stderr."""
    from lfbd.cli._main import main

    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("lfbd: error: ") and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err
    return err
