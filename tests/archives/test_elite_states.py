"""The valid elites' states kept from the search's rollouts (`EliteStates`)."""

import pickle

import numpy as np
import pytest

import lfbd
from lfbd._loop import RunState
from lfbd.archives import hashed
from lfbd.measure_space import MeasureSpace
from lfbd.store import EXTRA_FIELDS
from lfbd.trajectories import TrajectoryBatch


def _add(state: RunState, codes, objective, valid, seeds) -> int:
    """One batch added as the run loop adds it; returns the loop's valid count."""
    n = len(codes)
    fields = {
        "objective": np.asarray(objective, dtype=float),
        "measures": np.asarray(codes, dtype=float)[:, None],
        "valid": np.asarray(valid, dtype=bool),
        "log_likelihood": np.zeros(n),
        "rollout_seed": np.asarray(seeds, dtype=np.uint64),
    }
    # Trajectory i of this batch: length i + 1, every state equal to its seed.
    batch = TrajectoryBatch.from_list(
        [np.full((i + 1, 2), float(s)) for i, s in enumerate(seeds)]
    )
    state.archive.add(np.zeros((n, 1)), **fields)
    state.note_added(fields, batch)
    assert state.valid_elites == int(state.archive.data("valid").sum())
    return state.valid_elites


def _state() -> RunState:
    space = MeasureSpace(low=np.zeros(1), high=np.full(1, 9.0), discrete=True)
    archive = hashed(solution_dim=1, measure_space=space, extra_fields=EXTRA_FIELDS)
    state = RunState(archive=archive, scheduler=None, rng=None)  # type: ignore[arg-type]
    state.count_valid()
    return state


def _held(state: RunState) -> TrajectoryBatch | None:
    data = state.archive.data()
    valid = data["valid"].astype(bool)
    return state.elite_states.batch(data["index"][valid], data["rollout_seed"][valid])


def test_the_row_that_won_each_cell_is_kept_while_the_elite_there_is_valid():
    state = _state()
    # Codes 1 and 2 twice in one batch: the better row (seed 11, seed 12) wins.
    batch = ([1, 1, 2, 2, 3], [0, 5, 9, 1, 2], [1, 1, 1, 1, 0], [10, 11, 12, 13, 14])
    assert _add(state, *batch) == 2
    held = _held(state)
    data = state.archive.data()
    seeds = data["rollout_seed"][data["valid"].astype(bool)]
    assert [float(t[0, 0]) for t in held] == [float(s) for s in seeds]
    assert sorted(float(t[0, 0]) for t in held) == [11.0, 12.0]
    # A better, not-valid elite takes code 1's cell; a worse valid one does not.
    assert _add(state, [1, 2], [50, -5], [0, 1], [20, 21]) == 1
    assert [float(t[0, 0]) for t in _held(state)] == [12.0]
    # Code 1's cell is valid again with a better elite: its states replace the old.
    assert _add(state, [1], [60], [1], [30]) == 2
    assert sorted(float(t[0, 0]) for t in _held(state)) == [12.0, 30.0]
    # A new session counts the archive afresh.
    state.count_valid()
    assert state.valid_elites == 2


def test_a_checkpoint_holds_no_states_and_the_run_then_re_simulates():
    state = _state()
    _add(state, [1], [1], [1], [7])
    restored = pickle.loads(pickle.dumps(state.elite_states))
    assert len(restored) == 0 and not restored.complete
    data = state.archive.data()
    assert restored.batch(data["index"], data["rollout_seed"]) is None
    empty = np.array([], dtype=np.int64)
    assert state.elite_states.batch(empty, empty) is None
    # An entry whose elite changed since is never read.
    assert state.elite_states.batch(data["index"], data["rollout_seed"] + 1) is None


@pytest.mark.parametrize(
    "archive", [{"name": "hashed"}, {"name": "cvt", "centroids": 200}]
)
def test_a_run_reads_the_kept_states_and_they_equal_a_re_simulation(archive):
    run = lfbd.run(
        "planning-multimodal",
        {
            "evaluations": 3000,
            "initial_samples": 1000,
            "batch_size": 500,
            "archive": archive,
            "plots": False,
        },
        save=False,
        progress=False,
    )
    assert run.elite_states is None  # read by the analysis, not simulated again
    kept = run.valid_trajectories()
    data = run.archive.data()
    fresh = run.environment.evaluate(
        data["solution"][data["valid"]], data["rollout_seed"][data["valid"]]
    ).states
    assert len(kept) == int(data["valid"].sum()) > 0
    np.testing.assert_array_equal(kept.offsets, fresh.offsets)
    np.testing.assert_array_equal(kept.states, fresh.states)


def test_a_state_saved_before_it_kept_a_valid_count_is_recounted():
    state = _state()
    _add(state, [1, 2], [1, 2], [1, 0], [7, 8])
    saved = dict(state.__dict__)
    for name in ("elite_states", "valid_elites", "valid_at"):
        del saved[name]
    old = RunState.__new__(RunState)
    old.__setstate__(saved)
    assert old.elite_states is None
    old.count_valid()
    assert old.valid_elites == 1
