"""Rollouts on a pool of Ray actors, each owning an environment built from the spec.

A batch is cut into a few large chunks (one Ray call per rollout would cost more than
the rollout), about two chunks are kept in flight per actor with ``ray.wait``, and the
results are put back in order. An actor that dies mid-chunk is replaced and the chunk
re-run, up to ``max_retries`` times per chunk; an exception raised by the environment
itself is not retried. Ray is imported only when this evaluator is built.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import socket
import sys
import tempfile
import threading
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from lfbd.envs import EnvironmentSpec, Rollouts
from lfbd.evaluators._base import EvaluationError, Evaluator

#: Environment variables of every rollout actor: one thread per actor, since each
#: actor holds one CPU.
WORKER_ENV_VARS = {
    "LFBD_CPU_SHARE": "1",  # lfbd.utils.cpu_share(), for plugins' own pools
    "OMP_WAIT_POLICY": "PASSIVE",
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


class _RolloutWorker:
    """Body of a rollout actor: one environment, rebuilt from its spec."""

    def __init__(self, name: str, kwargs: dict[str, Any]) -> None:
        self.environment = EnvironmentSpec(name, kwargs).make()

    def pid(self) -> int:
        return os.getpid()

    def evaluate(self, params: np.ndarray, seeds: np.ndarray) -> tuple[Rollouts, float]:
        start = time.process_time()
        rollouts = self.environment.evaluate(params, seeds)
        return rollouts, time.process_time() - start


def _import_ray():
    try:
        import ray
    except ImportError as error:
        raise EvaluationError(
            "The 'ray' evaluator needs Ray, which is not installed: "
            "pip install 'lfbd[ray]'."
        ) from error
    return ray


_QUIET = {"log_to_driver": False, "logging_level": "ERROR"}


def init_local_ray(
    num_cpus: int,
    *,
    object_store_memory_mb: int = 256,
    pythonpath: Sequence[str | os.PathLike] = (),
):
    """Starts a new local Ray instance, quietly, and returns the ``ray`` module.

    ``address="local"`` always starts a fresh instance: a plain ``ray.init()`` would
    silently join (or fail on a stale) cluster left by ``ray start`` on the machine.
    No dashboard, usage statistics off, workers' logs kept out of the terminal.

    Args:
        num_cpus: CPUs the instance offers (one per rollout actor).
        object_store_memory_mb: Object store size, small enough for containers.
        pythonpath: Folders put first on the workers' ``PYTHONPATH`` (e.g. where
            test or benchmark environments live).
    """
    ray = _import_ray()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    kwargs: dict[str, Any] = {}
    if pythonpath:
        paths = [str(p) for p in pythonpath]
        if os.environ.get("PYTHONPATH"):
            paths.append(os.environ["PYTHONPATH"])
        kwargs["runtime_env"] = {"env_vars": {"PYTHONPATH": os.pathsep.join(paths)}}
    ray.init(
        address="local",
        num_cpus=num_cpus,
        include_dashboard=False,
        object_store_memory=object_store_memory_mb * 2**20,
        **_QUIET,
        **kwargs,
    )
    return ray


def connect_ray(
    address: str | None,
    num_cpus: int,
    *,
    object_store_memory_mb: int = 256,
    connect_timeout_s: float = 30.0,
) -> bool:
    """Connects this process to Ray unless it already is; returns whether it did
    (and so should shut Ray down when done).

    Args:
        address: None or ``"local"``: a new embedded instance of ``num_cpus`` CPUs
            ([`init_local_ray()`][lfbd.evaluators.init_local_ray]); else a cluster's
            address, joined within ``connect_timeout_s``.
    """
    ray = _import_ray()
    if ray.is_initialized():
        return False
    if address in (None, "local"):
        init_local_ray(num_cpus, object_store_memory_mb=object_store_memory_mb)
    else:
        _join_cluster(ray, address, connect_timeout_s)
    return True


def _join_cluster(ray, address: str, timeout_s: float) -> None:
    """``ray.init(address)``, giving up after ``timeout_s`` with one sentence.

    A ``host:port`` address is probed over TCP first (Ray itself keeps retrying an
    unreachable address for minutes); then ``ray.init`` runs in a helper thread that
    is abandoned after ``timeout_s``, for an address where something listens but
    never answers as a Ray head.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_BACKEND_LOG_LEVEL", "error")  # no retry chatter
    hint = (
        "Is `ray start --head` running there? (evaluator.connect_timeout_s sets the "
        "wait.)"
    )
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if sep and port.isdigit() and host:
        try:
            socket.create_connection((host, int(port)), timeout=timeout_s).close()
        except OSError as error:
            raise EvaluationError(
                f"Cannot reach the Ray cluster at {address!r} within {timeout_s:g} s: "
                f"{error.strerror or error}. {hint}"
            ) from error
    os.environ.setdefault(
        "RAY_gcs_server_request_timeout_seconds", str(max(1, int(timeout_s)))
    )
    outcome: dict[str, BaseException | bool] = {}

    def join() -> None:
        try:
            ray.init(address=address, **_QUIET)
            outcome["joined"] = True
        except BaseException as error:  # handed to the calling thread
            outcome["error"] = error

    joiner = threading.Thread(target=join, name="lfbd-ray-join", daemon=True)
    with _without_ray_core_lines():
        joiner.start()
        joiner.join(timeout_s)
    if joiner.is_alive():
        raise EvaluationError(
            f"The Ray cluster at {address!r} did not answer within {timeout_s:g} s "
            f"(something listens there, but not a Ray head?). {hint}"
        )
    failure = outcome.get("error")
    if isinstance(failure, BaseException) and _NO_CLUSTER in str(failure):
        # Ray's advice names its own flags (--address, RAY_ADDRESS): say lfbd's.
        raise EvaluationError(
            f"Cannot join the Ray cluster at {address!r}: no Ray cluster is running "
            "on this machine. Start one first (ray get-auth-token --generate, then "
            "ray start --head: the scaling page of the docs), give the head's "
            "address (--ray-address HOST:6379, or evaluator.address in the config), "
            "or leave the address out for an embedded Ray (--workers N)."
        ) from failure
    if isinstance(failure, BaseException):
        raise EvaluationError(
            f"Cannot join the Ray cluster at {address!r}: {_cause(failure)}"
        ) from failure


#: A line of Ray's C++ core (``[2026-12-22 09:12:03,451 I 7427 7427] logging.cc:305: ``)
_RAY_CORE_LINE = re.compile(r"^\[\d{4}-\d\d-\d\d [\d:,]+ [A-Z] \d+ \d+\] \S+:\d+: ")


@contextlib.contextmanager
def _without_ray_core_lines():
    """Inside, the process's standard error (file descriptor 2, where Ray's core
    writes) goes to a temporary file; on leaving, what was written there is passed
    on without Ray's own log lines (``logging.cc: Set ray log level ...``, said
    because ``RAY_BACKEND_LOG_LEVEL`` is set; nothing above that level)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            captured.seek(0)
            text = captured.read().decode(errors="replace")
            kept = [
                line
                for line in text.splitlines(keepends=True)
                if not _RAY_CORE_LINE.match(line)
            ]
            sys.stderr.write("".join(kept))


#: What ``ray.init(address="auto")`` says when no cluster runs on the machine.
_NO_CLUSTER = "Could not find any running Ray instance"


class RayEvaluator(Evaluator):
    """Evaluates batches on ``workers`` Ray actors.

    With no ``address``, an embedded local Ray is started with ``num_cpus=workers``
    (no dashboard, usage statistics off, workers' logs kept out of the terminal) and
    shut down by [`close()`][lfbd.evaluators.RayEvaluator.close]; if this process is
    already connected to Ray (a notebook, a test session), that connection is used and
    left open. With an ``address`` (``"auto"``, ``"host:port"`` or
    ``"ray://host:port"``, the last needing ``ray[client]``) the evaluator joins that
    cluster and leaves it running.

    Args:
        spec: The environment spec every actor builds its environment from.
        workers: Number of actors (one CPU each). Default: the CPUs Ray reports.
        address: Cluster to join, or None for an embedded local Ray.
        chunk_size: Rollouts per Ray call. Default: a batch split into two chunks
            per worker.
        max_retries: Re-runs of a chunk whose actor died before the run fails.
        object_store_memory_mb: Object store of an embedded Ray, in MiB.
        inflight_per_worker: Chunks kept in flight per actor.
        connect_timeout_s: How long to try reaching the cluster at ``address``
            before giving up with an error naming it.
    """

    def __init__(
        self,
        spec: EnvironmentSpec,
        *,
        workers: int | None = None,
        address: str | None = None,
        chunk_size: int | None = None,
        max_retries: int = 3,
        object_store_memory_mb: int = 256,
        inflight_per_worker: int = 2,
        connect_timeout_s: float = 30.0,
    ) -> None:
        if workers is not None and workers < 1:
            raise ValueError(f"evaluator.workers must be at least 1, got {workers}.")
        if chunk_size is not None and chunk_size < 1:
            raise ValueError(
                f"evaluator.chunk_size must be at least 1, got {chunk_size}."
            )
        if max_retries < 0:
            raise ValueError(
                f"evaluator.max_retries must be at least 0, got {max_retries}."
            )
        if inflight_per_worker < 1:
            raise ValueError(
                "evaluator.inflight_per_worker must be at least 1, got "
                f"{inflight_per_worker}."
            )
        ray = self._ray = _import_ray()
        self.spec = spec
        self.address = address
        self.chunk_size = chunk_size
        self.max_retries = max_retries
        self.inflight_per_worker = inflight_per_worker
        self._owns_ray = connect_ray(
            address,
            workers or os.cpu_count() or 1,
            object_store_memory_mb=object_store_memory_mb,
            connect_timeout_s=connect_timeout_s,
        )
        self.workers = int(
            workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        )
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0)(_RolloutWorker)
        self._actors: list[Any] = [self._new_actor() for _ in range(self.workers)]
        self._cpu_time = 0.0
        try:
            ray.get([actor.pid.remote() for actor in self._actors])
        except ray.exceptions.RayError as error:
            self.close()
            if getattr(error, "actor_init_failed", False) or isinstance(
                error, ray.exceptions.RayTaskError
            ):
                raise EvaluationError(
                    f"The rollout actors could not build environment {spec.name!r}: "
                    f"{_cause(error)}"
                ) from error
            raise EvaluationError(
                "A rollout actor's process died while it was starting (killed or "
                f"crashed, not an error of environment {spec.name!r}): "
                f"{_cause(error)}"
            ) from error

    def _new_actor(self):
        return self._actor_class.options(
            runtime_env={"env_vars": WORKER_ENV_VARS}
        ).remote(self.spec.name, self.spec.kwargs)

    @property
    def worker_cpu_time_s(self) -> float:
        return self._cpu_time

    def evaluate(self, params: np.ndarray, seeds: np.ndarray) -> Rollouts:
        """Rolls out ``(n, param_dim)`` policies on the actors; results in order.

        Raises:
            EvaluationError: A chunk's actor died more than ``max_retries`` times,
                or the environment raised; the message names the chunk and cause.
        """
        ray = self._ray
        params = np.asarray(params, dtype=np.float64)
        seeds = np.asarray(seeds)
        n = len(params)
        size = self.chunk_size or max(1, math.ceil(n / (2 * self.workers)))
        bounds = [(start, min(start + size, n)) for start in range(0, n, size)]
        pending = deque(range(len(bounds)))
        attempts = [0] * len(bounds)
        results: list[Rollouts | None] = [None] * len(bounds)
        in_flight: dict[Any, tuple[int, int]] = {}  # ref -> (chunk, actor slot)
        load = [0] * self.workers
        self._refill()

        while pending or in_flight:
            if not any(actor is not None for actor in self._actors):
                raise EvaluationError(
                    f"Every rollout actor was lost (their nodes died) and the "
                    f"cluster has no free CPU to replace them; {len(pending)} chunks "
                    "of this batch are left."
                )
            for slot in range(self.workers):
                if self._actors[slot] is None:  # lost with its node, not replaced
                    continue
                while pending and load[slot] < self.inflight_per_worker:
                    chunk = pending.popleft()
                    a, b = bounds[chunk]
                    ref = self._actors[slot].evaluate.remote(params[a:b], seeds[a:b])
                    in_flight[ref] = (chunk, slot)
                    load[slot] += 1
            (ref,), _ = ray.wait(list(in_flight), num_returns=1)
            chunk, slot = in_flight.pop(ref)
            load[slot] -= 1
            a, b = bounds[chunk]
            try:
                rollouts, cpu = ray.get(ref)
            except (
                ray.exceptions.RayActorError,
                ray.exceptions.WorkerCrashedError,
            ) as e:
                attempts[chunk] += 1
                if attempts[chunk] > self.max_retries:
                    raise EvaluationError(
                        f"Chunk {chunk} (rollouts {a}-{b - 1} of this batch) failed "
                        f"{attempts[chunk]} times: its worker died ({_cause(e)}); "
                        f"giving up after {self.max_retries} retries."
                    ) from e
                self._replace(slot)
                pending.appendleft(chunk)
                continue
            except ray.exceptions.RayTaskError as e:
                raise EvaluationError(
                    f"Chunk {chunk} (rollouts {a}-{b - 1} of this batch) raised in "
                    f"environment {self.spec.name!r}: {_cause(e)}"
                ) from e
            results[chunk] = rollouts
            self._cpu_time += cpu
        return Rollouts.concatenate([r for r in results if r is not None])

    def _replace(self, slot: int) -> None:
        """Replaces the actor of ``slot`` unless a newer one already took its place.

        When the cluster has no free CPU for a replacement (its node is gone), the
        slot is left empty and the batch goes on with the other actors;
        [`evaluate()`][lfbd.evaluators.RayEvaluator.evaluate] refills empty slots when
        CPUs come back.
        """
        actor = self._actors[slot]
        if actor is None:
            return
        try:
            alive = self._ray.get(actor.pid.remote(), timeout=5)
        except Exception:
            alive = None
        if alive is None:
            self._ray.kill(actor, no_restart=True)
            self._actors[slot] = self._new_actor() if self._cpu_free() else None

    def _cpu_free(self) -> bool:
        return self._ray.available_resources().get("CPU", 0.0) >= 1.0

    def _refill(self) -> None:
        """Starts actors in empty slots while the cluster has a CPU free."""
        for slot, actor in enumerate(self._actors):
            if actor is None and self._cpu_free():
                self._actors[slot] = self._new_actor()

    def close(self) -> None:
        """Stops the actors; shuts down Ray if this evaluator started it."""
        ray = self._ray
        for actor in getattr(self, "_actors", []):
            if actor is None:
                continue
            with contextlib.suppress(Exception):  # an actor that is already gone
                ray.kill(actor, no_restart=True)
        self._actors = []
        if self._owns_ray and ray.is_initialized():
            ray.shutdown()
            self._owns_ray = False


def _cause(error: BaseException) -> str:
    """The first line of a Ray error, without Ray's traceback decoration."""
    cause = getattr(error, "cause", None)
    if isinstance(cause, BaseException):
        return f"{type(cause).__name__}: {cause}"
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(error))  # Ray's terminal colours
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    # An error raised inside an actor's constructor ends Ray's text with its
    # traceback; its last line ("RuntimeError: ...") is the message a user needs.
    raised = [line for line in lines if _RAISED.match(line)]
    if raised:
        return raised[-1]
    return lines[0] if lines else type(error).__name__


_RAISED = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Warning|Exit)(: |$)")
