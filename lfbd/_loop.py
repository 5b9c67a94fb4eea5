"""The search loop (Alg. 2) as build → state → iterate.

- `Components` are what a run uses but never saves: the config,
  the environment, the demonstrations, the fitted encoder and the evaluator. They are
  rebuilt on resume (the encoder comes from the checkpoint, not from a refit).
- `RunState` is everything that changes: the archive with the ribs
  `Scheduler` and its emitters (pickled together so that
  their shared archive survives a checkpoint), the initial-sample RNG, the counters,
  the metrics rows and the elapsed time. A checkpoint is a
  `RunState`.
- `iterate()` runs batches on them and yields one record (a metrics
  row) per iteration; what happens with the records (progress bar, metrics file,
  checkpoints, a logger) is up to the callbacks ([`lfbd.callbacks`][lfbd.callbacks]).

Example:

```python
components = Components.build(config, environment, demos)  # fits the encoder
state = RunState.fresh(components)
for record in iterate(components, state):
    print(record["evaluations"], record["archive_size"])
```

"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ribs.archives import ArchiveBase
from ribs.schedulers import Scheduler

from lfbd.archives._elite_states import EliteStates
from lfbd.config._schema import ExperimentConfig
from lfbd.encoders import Encoder
from lfbd.envs import Environment, EnvironmentSpec
from lfbd.evaluators import Evaluator
from lfbd.registry import _plugins as plugins
from lfbd.store import EXTRA_FIELDS
from lfbd.trajectories import TrajectoryBatch
from lfbd.utils._seeding import component_seeds, rollout_seeds

#: The columns of ``metrics.csv``: one record per iteration.
METRIC_COLUMNS = [
    "iteration",
    "phase",
    "evaluations",
    "archive_size",
    "valid_elites",
    "qd_score",
    "best_reward",
    "wall_time_s",
]


def _split(total: int, parts: int) -> list[int]:
    base, extra = divmod(total, parts)
    return [base + (1 if i < extra else 0) for i in range(parts)]


@dataclass
class Components:
    """The parts of a run that are built, not saved.

    Attributes:
        config: The resolved config.
        environment: Built from the config's spec.
        demos: The demonstrations the encoder was fitted on.
        encoder: The fitted encoder.
        evaluator: Where rollouts run (local or Ray actors).
    """

    config: ExperimentConfig
    environment: Environment
    demos: TrajectoryBatch
    encoder: Encoder
    evaluator: Evaluator

    @classmethod
    def build(
        cls,
        config: ExperimentConfig,
        environment: Environment,
        demos: TrajectoryBatch,
        encoder: Encoder | None = None,
    ) -> Components:
        """Builds the encoder and the evaluator from the config.

        Args:
            config: The resolved config.
            environment: Built from its spec.
            demos: The demonstrations.
            encoder: A fitted encoder (a resumed run's); None fits the config's
                encoder on ``demos``.
        """
        if encoder is None:
            encoder_cls = plugins.load("encoders", config.encoder.name)
            encoder = encoder_cls(**config.encoder.kwargs).fit(demos)
        spec = EnvironmentSpec(config.environment.name, config.environment.kwargs)
        factory = plugins.load("evaluators", config.evaluator.name)
        evaluator = factory(spec, **config.evaluator.kwargs)
        return cls(config, environment, demos, encoder, evaluator)

    @property
    def bounds(self) -> np.ndarray:
        """``(param_dim, 2)`` parameter bounds of the environment."""
        return np.asarray(self.environment.param_bounds, dtype=np.float64)


@dataclass
class Clock:
    """Wall and CPU time of a run, across the sessions of a resumed run: the one
    place a run's time is kept.

    Attributes:
        wall_before: Wall seconds of earlier sessions.
        cpu_before: CPU seconds of earlier sessions (driver and workers).
        rollout_s: Seconds spent in the evaluator, all sessions.
    """

    wall_before: float = 0.0
    cpu_before: float = 0.0
    rollout_s: float = 0.0
    _wall_start: float = field(default_factory=time.perf_counter, repr=False)
    _cpu_start: float = field(default_factory=time.process_time, repr=False)

    def restart(self) -> None:
        """Starts this session's count now (after loading a checkpoint)."""
        self._wall_start, self._cpu_start = time.perf_counter(), time.process_time()

    def wall_s(self) -> float:
        return self.wall_before + time.perf_counter() - self._wall_start

    def cpu_s(self, evaluator: Evaluator) -> float:
        session = time.process_time() - self._cpu_start
        return self.cpu_before + session + evaluator.worker_cpu_time_s

    def saved(self, evaluator: Evaluator) -> Clock:
        """A copy to checkpoint: this session folded into the ``before`` fields."""
        return Clock(self.wall_s(), self.cpu_s(evaluator), self.rollout_s)


@dataclass
class RunState:
    """Everything of a run that changes; what a checkpoint saves.

    Attributes:
        archive: The ribs archive (elites carry ``valid`` and ``log_likelihood``).
        scheduler: The ribs scheduler over ``archive`` with the emitters.
        rng: Draws the uniform initial samples.
        evaluations: Rollouts so far.
        initial_remaining: Initial samples still to draw.
        rows: One metrics record per iteration so far.
        clock: Elapsed time.
        elite_states: The valid elites' states from the search's own rollouts,
            for the post-run steps (not checkpointed: a resumed run re-simulates);
            None when the config asks for neither the analysis nor the plots.
        valid_elites: Valid elites in the archive (counted when `iterate()`
            starts, then kept up to date per batch).
        valid_at: ``(>= cells,)`` bool, whether the elite at each archive index is
            valid (as ``valid_elites``).
    """

    archive: ArchiveBase
    scheduler: Scheduler
    rng: np.random.Generator
    evaluations: int = 0
    initial_remaining: int = 0
    rows: list[dict[str, Any]] = field(default_factory=list)
    clock: Clock = field(default_factory=Clock)
    elite_states: EliteStates | None = field(default_factory=EliteStates, repr=False)
    valid_elites: int = 0
    valid_at: np.ndarray = field(
        default_factory=lambda: np.zeros(0, dtype=bool), repr=False
    )

    @classmethod
    def fresh(cls, components: Components, clock: Clock | None = None) -> RunState:
        """The state before the first batch: an empty archive, the emitters."""
        config, environment = components.config, components.environment
        n_emitters = len(config.emitters)
        sample_seed, archive_seed, *emitter_seeds = component_seeds(
            config.seed, 2 + n_emitters
        )
        archive_factory = plugins.load("archives", config.archive.name)
        archive = archive_factory(
            solution_dim=environment.param_dim,
            measure_space=components.encoder.measure_space,
            extra_fields=EXTRA_FIELDS,
            qd_score_offset=environment.qd_score_offset,
            seed=archive_seed,
            **config.archive.kwargs,
        )
        emitters = []
        for section, size, emitter_seed in zip(
            config.emitters,
            _split(config.batch_size, n_emitters),
            emitter_seeds,
            strict=True,
        ):
            factory = plugins.load("emitters", section.name)
            emitters.append(
                factory(
                    archive,
                    bounds=components.bounds,
                    batch_size=size,
                    seed=emitter_seed,
                    **section.kwargs,
                )
            )
        return cls(
            archive=archive,
            scheduler=Scheduler(archive, emitters),
            rng=np.random.default_rng(sample_seed),
            initial_remaining=config.initial_samples,
            clock=clock or Clock(),
            elite_states=EliteStates() if config.analysis or config.plots else None,
        )

    def __setstate__(self, saved: dict[str, Any]) -> None:
        """Unpickles a checkpoint, also one written before the state kept its own
        valid count (`count_valid()` recounts when the search goes on)."""
        self.__dict__.update(
            {"elite_states": None, "valid_elites": 0, "valid_at": np.zeros(0, bool)}
        )
        self.__dict__.update(saved)

    def count_valid(self) -> None:
        """Counts the archive's valid elites (once per session: `note_added()`
        keeps the count after each batch)."""
        data = self.archive.data(["index", "valid"])
        valid = np.asarray(data["valid"], dtype=bool)
        self.valid_at = np.zeros(max(1024, 2 * len(valid)), dtype=bool)
        indices = np.asarray(data["index"], dtype=np.int64)
        if len(indices):
            self._grow_valid_at(int(indices.max()))
            self.valid_at[indices] = valid
        self.valid_elites = int(np.count_nonzero(valid))

    def note_added(
        self, fields: dict[str, np.ndarray], states: TrajectoryBatch
    ) -> None:
        """Notes what a batch just added to the archive changed: which cells hold
        a valid elite (and how many do), and the states of the valid rows that
        became elites (`elite_states`).

        A row became an elite when the archive's elite in its cell now carries
        the row's rollout seed (unique per evaluation): one lookup of the batch's
        cells, whatever the archive's size.

        Args:
            fields: The batch's fields as added (``measures``, ``valid``,
                ``rollout_seed``, ...), ``n`` rows each.
            states: The batch's ``n`` trajectories.
        """
        occupied, after = self.archive.retrieve(fields["measures"])
        won = np.flatnonzero(
            np.asarray(occupied, dtype=bool)
            & (np.asarray(after["rollout_seed"]) == fields["rollout_seed"])
        )
        if not len(won):
            return
        indices = np.asarray(after["index"], dtype=np.int64)[won]
        valid = np.asarray(fields["valid"], dtype=bool)[won]
        self._grow_valid_at(int(indices.max()))
        self.valid_elites += int(np.count_nonzero(valid)) - int(
            np.count_nonzero(self.valid_at[indices])
        )
        self.valid_at[indices] = valid
        if self.elite_states is not None:
            self.elite_states.record(
                won[valid], indices[valid], fields["rollout_seed"][won[valid]], states
            )

    def _grow_valid_at(self, index: int) -> None:
        if index >= len(self.valid_at):
            grown = np.zeros(max(2 * len(self.valid_at), index + 1), dtype=bool)
            grown[: len(self.valid_at)] = self.valid_at
            self.valid_at = grown

    def done(self, config: ExperimentConfig) -> bool:
        """Whether the budget is spent."""
        return self.initial_remaining == 0 and self.evaluations >= config.evaluations

    def summary(self, components: Components) -> dict[str, Any]:
        """The run's figures (``summary.json``) as of now."""
        config, encoder = components.config, components.encoder
        last = self.rows[-1] if self.rows else {}
        stats = self.archive.stats
        fitted = encoder.fitted_summary()
        regions = encoder.state_regions()
        return {
            "name": config.name,
            "seed": config.seed,
            "evaluations": self.evaluations,
            "total_solutions": len(self.archive),
            "valid_solutions": int(last.get("valid_elites", 0)),
            "qd_score": float(stats.qd_score),
            "coverage": float(stats.coverage),
            "best_reward": last.get("best_reward", float("nan")),
            "n_components": len(regions[0]) if regions is not None else None,
            "code_dim": encoder.measure_space.dim,
            **({"encoder": fitted} if fitted else {}),
            "completed": self.done(config),
            "wall_time_s": self.clock.wall_s(),
            "cpu_time_s": self.clock.cpu_s(components.evaluator),
            "evaluator": config.evaluator.name,
            "workers": int(components.evaluator.workers),
            "rollouts_per_s": self.evaluations / max(self.clock.rollout_s, 1e-12),
        }


def iterate(components: Components, state: RunState) -> Iterator[dict[str, Any]]:
    """Runs batches until the budget is spent, yielding each iteration's record.

    Uniform initial samples come first (``initial_samples``, in batches of
    ``batch_size``), then ask / evaluate / tell rounds of the emitters. The budget is
    never exceeded: of a last batch larger than what ``evaluations`` has left, only
    that many are evaluated and added to the archive (its emitters, whose search
    ends there, are not told). ``state`` is
    updated in place before each record is yielded, so a consumer that stops
    iterating (Ctrl-C) leaves a consistent state to checkpoint.
    """
    config = components.config
    state.count_valid()
    while not state.done(config):
        if state.initial_remaining > 0:
            n = min(state.initial_remaining, config.batch_size)
            low, high = components.bounds[:, 0], components.bounds[:, 1]
            params = state.rng.uniform(low, high, size=(n, len(low)))
            fields, states = _evaluate(components, state, params)
            state.archive.add(params, **fields)
            state.note_added(fields, states)
            state.initial_remaining -= n
            phase = "initial"
        else:
            params = state.scheduler.ask()
            left = config.evaluations - state.evaluations
            fields, states = _evaluate(components, state, params[:left])
            if len(params) > left:  # the last batch: what the budget has left
                state.archive.add(params[:left], **fields)
            else:
                state.scheduler.tell(**fields)
            state.note_added(fields, states)
            phase = "mutation"
        yield _record(state, phase)


def _evaluate(
    components: Components, state: RunState, params: np.ndarray
) -> tuple[dict[str, np.ndarray], TrajectoryBatch]:
    """Rolls out and encodes one batch: the fields ribs' ``add`` / ``tell`` take,
    and the batch's trajectories."""
    seeds = rollout_seeds(components.config.seed, state.evaluations, len(params))
    start = time.perf_counter()
    rollouts = components.evaluator.evaluate(params, seeds)
    state.clock.rollout_s += time.perf_counter() - start
    codes, log_likelihood = components.encoder.encode_and_score(rollouts.states)
    state.evaluations += len(params)
    fields = {
        "objective": rollouts.reward,
        "measures": codes,
        "valid": rollouts.valid,
        "log_likelihood": log_likelihood,
        "rollout_seed": seeds,
    }
    return fields, rollouts.states


def _record(state: RunState, phase: str) -> dict[str, Any]:
    stats = state.archive.stats
    row = {
        "iteration": len(state.rows),
        "phase": phase,
        "evaluations": state.evaluations,
        "archive_size": len(state.archive),
        "valid_elites": state.valid_elites,
        "qd_score": float(stats.qd_score),
        "best_reward": float("nan") if stats.obj_max is None else float(stats.obj_max),
        "wall_time_s": state.clock.wall_s(),
    }
    state.rows.append(row)
    return row
