"""The Ray evaluator on a real local Ray: determinism, worker deaths, clusters."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

import lfbd
from lfbd.envs import EnvironmentSpec
from lfbd.evaluators import EvaluationError, RayEvaluator, rollout_seeds
from tests.helpers import assert_same_archive

# Ray / subprocesses; the suite's Ray tests share one worker (and one Ray) under xdist.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]

SMALL = ["evaluations=3000", "initial_samples=1000", "batch_size=500"]


def run(overrides, **kwargs):
    # The test environments are import targets (tests.helpers:...), not plugins.
    return lfbd.run(
        "planning-multimodal",
        overrides=SMALL + overrides,
        progress=False,
        save=False,
        allow_import_targets=True,
        **kwargs,
    )


@pytest.fixture(scope="module")
def local_run():
    return run([])


def test_local_ray1_and_ray2_give_the_same_archive(ray_session, local_run):
    one = run(["evaluator.name=ray", "evaluator.workers=1"])
    two = run(["evaluator.name=ray", "evaluator.workers=2", "evaluator.chunk_size=97"])
    assert_same_archive(local_run, one)
    assert_same_archive(local_run, two)
    assert two.summary["evaluator"] == "ray" and two.summary["workers"] == 2
    assert two.summary["rollouts_per_s"] > 0
    assert ray_session.is_initialized()  # the session's Ray is left running


def test_results_come_back_in_order(ray_session):
    spec = EnvironmentSpec("planning")
    params = np.random.default_rng(0).uniform(-5, 5, size=(101, 6))
    with RayEvaluator(spec, workers=2, chunk_size=7) as evaluator:
        rollouts = evaluator.evaluate(params, rollout_seeds(0, 0, 101))
        assert evaluator.worker_cpu_time_s > 0
    expected = spec.make().evaluate(params)
    np.testing.assert_array_equal(rollouts.reward, expected.reward)
    np.testing.assert_array_equal(rollouts.states.states, expected.states.states)


def crashing(tmp_path, **kwargs):
    marker = tmp_path / "crash"
    marker.touch()
    env = {
        "name": "tests.helpers:CrashingPlanningEnvironment",
        "crash_marker": str(marker),
        "crash_at": 1700,
        **kwargs,
    }
    return marker, [f"environment={env!r}".replace("'", '"')]


def test_a_worker_death_is_survived_and_changes_nothing(
    ray_session, local_run, tmp_path
):
    marker, env = crashing(tmp_path)
    result = run([*env, "evaluator.name=ray", "evaluator.workers=2"])
    assert not marker.exists()  # the worker really died once
    assert result.summary["evaluations"] == local_run.summary["evaluations"]
    assert_same_archive(local_run, result)


def test_exhausted_retries_fail_naming_the_chunk(ray_session, tmp_path):
    marker, env = crashing(tmp_path, crash_once=False)
    with pytest.raises(
        EvaluationError,
        match=r"Chunk \d+ \(rollouts \d+-\d+ of this "
        r"batch\) failed 2 times: its worker died.*after 1 retries",
    ):
        run(
            [
                *env,
                "evaluator.name=ray",
                "evaluator.workers=2",
                "evaluator.max_retries=1",
            ]
        )
    assert marker.exists()


def test_an_environment_error_is_not_retried(ray_session):
    env = [
        'environment={"name": "tests.helpers:FailingPlanningEnvironment", '
        '"fail_at": 2000}'
    ]
    with pytest.raises(
        EvaluationError, match=r"raised in environment.*simulator exploded"
    ):
        run([*env, "evaluator.name=ray", "evaluator.workers=2"])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_joining_a_running_cluster(tmp_path):
    port = free_port()
    environment = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    ray_bin = os.path.join(os.path.dirname(sys.executable), "ray")
    head = subprocess.Popen(
        [
            ray_bin,
            "start",
            "--head",
            "--node-ip-address",
            "127.0.0.1",
            "--port",
            str(port),
            "--num-cpus",
            "1",
            "--include-dashboard",
            "false",
            "--disable-usage-stats",
            "--block",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=environment,
    )
    try:
        deadline = time.monotonic() + 90
        while (
            subprocess.run(
                [ray_bin, "status", "--address", f"127.0.0.1:{port}"],
                capture_output=True,
                env=environment,
                check=False,
            ).returncode
            != 0
        ):
            assert head.poll() is None, "ray start --head exited"
            assert time.monotonic() < deadline, "the head node did not come up"
            time.sleep(1)
        out = tmp_path / "joined"
        lfbd_bin = os.path.join(os.path.dirname(sys.executable), "lfbd")
        done = subprocess.run(
            [
                lfbd_bin,
                "run",
                "planning-multimodal",
                *[f"--set={o}" for o in SMALL],
                "--ray-address",
                f"127.0.0.1:{port}",
                "--out",
                str(out),
                "--no-progress",
                "--json",
            ],
            capture_output=True,
            text=True,
            timeout=240,
            env=environment,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        assert '"evaluator": "ray"' in done.stdout
        assert head.poll() is None  # the cluster outlives the run
    finally:
        head.terminate()
        head.wait(timeout=60)


def test_cli_workers_flag_starts_and_stops_an_embedded_ray(tmp_path):
    lfbd_bin = os.path.join(os.path.dirname(sys.executable), "lfbd")
    done = subprocess.run(
        [
            lfbd_bin,
            "run",
            "planning-upper",
            *[f"--set={o}" for o in SMALL],
            "--workers",
            "2",
            "--out",
            str(tmp_path / "r"),
            "--no-progress",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=240,
        env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert '"workers": 2' in done.stdout
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize(
    ("raise_instead", "message"),
    [
        (False, r"process died while it was starting \(killed or crashed, not an"),
        (True, "could not build environment .*no licence for this simulator"),
    ],
)
def test_an_actor_dying_at_start_is_told_apart_from_a_broken_environment(
    ray_session, raise_instead, message
):
    spec = EnvironmentSpec(
        "tests.helpers:DyingOnStartEnvironment", {"raise_instead": raise_instead}
    )
    with pytest.raises(EvaluationError, match=message):
        RayEvaluator(spec, workers=1)


def test_a_run_on_actors_checks_its_constraints_on_actors_too(ray_session, tmp_path):
    """The search's actors hold the session's CPUs; the constraint checks' own
    actors get them once the search's are released (after the valid elites were
    re-simulated on them), and the figures are those of an in-process run."""
    constraint = ["constraints=[planning-second-obstacle]"]
    here = run(constraint)
    there = run([*constraint, "evaluator.name=ray", "evaluator.workers=2"])
    assert there.summary["constraints"] == here.summary["constraints"]
    assert there.summary["analysis"] == here.summary["analysis"]
    assert there.evaluator is None


def test_a_local_run_checks_its_constraints_on_the_constraint_evaluator(
    ray_session, monkeypatch
):
    """``constraint_evaluator`` gives only the constraint checks actors: the search
    stays in-process, and the figures are those of an all-local run."""
    from lfbd.registry import _plugins as plugins

    constraint = ["constraints=[planning-second-obstacle]"]
    here = run(constraint)
    loaded: list[str] = []
    real = plugins.load

    def recording(kind, name):
        if kind == "evaluators":
            loaded.append(name)
        return real(kind, name)

    monkeypatch.setattr(plugins, "load", recording)
    there = run([*constraint, "constraint_evaluator={name: ray, workers: 2}"])
    assert loaded[0] == "local" and "ray" in loaded
    assert there.config.evaluator.name == "local"
    assert there.summary["constraints"] == here.summary["constraints"]
    assert there.summary["analysis"] == here.summary["analysis"]
