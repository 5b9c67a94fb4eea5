"""The valid elites' states kept from the search's rollouts (`EliteStates`)."""

import pickle

import numpy as np
import pytest

import lfbd
from lfbd.archives import HashedArchive, hashed
from lfbd.archives._elite_states import EliteStates
from lfbd.measure_space import MeasureSpace
from lfbd.store import EXTRA_FIELDS
from lfbd.trajectories import TrajectoryBatch


def _archive() -> HashedArchive:
    space = MeasureSpace(low=np.zeros(1), high=np.full(1, 9.0), discrete=True)
    return hashed(solution_dim=1, measure_space=space, extra_fields=EXTRA_FIELDS)


def _add(archive, states: EliteStates, codes, objective, valid, seeds):
    n = len(codes)
    measures = np.asarray(codes, dtype=float)[:, None]
    seeds = np.asarray(seeds, dtype=np.uint64)
    archive.add(
        np.zeros((n, 1)),
        objective=np.asarray(objective, dtype=float),
        measures=measures,
        valid=np.asarray(valid, dtype=bool),
        log_likelihood=np.zeros(n),
        rollout_seed=seeds,
    )
    # Trajectory i of this batch: length i + 1, every state equal to its seed.
    trajectories = [np.full((i + 1, 2), float(s)) for i, s in enumerate(seeds)]
    states.record(
        archive,
        measures,
        seeds,
        np.asarray(valid),
        TrajectoryBatch.from_list(trajectories),
    )


def _held(archive, states: EliteStates) -> TrajectoryBatch | None:
    data = archive.data()
    return states.batch(data["index"][data["valid"].astype(bool)])


def test_the_row_that_won_each_cell_is_kept_and_a_not_valid_winner_drops_it():
    archive, states = _archive(), EliteStates()
    # Codes 1 and 2 twice in one batch: the better row (seed 11, seed 13) wins.
    _add(
        archive,
        states,
        [1, 1, 2, 2, 3],
        [0, 5, 9, 1, 2],
        [1, 1, 1, 1, 0],
        [10, 11, 12, 13, 14],
    )
    held = _held(archive, states)
    seeds = archive.data()["rollout_seed"][archive.data()["valid"].astype(bool)]
    assert [float(t[0, 0]) for t in held] == [float(s) for s in seeds]
    assert sorted(float(t[0, 0]) for t in held) == [11.0, 12.0]
    # A better, not-valid elite takes code 1's cell; a worse valid one does not.
    _add(archive, states, [1, 2], [50, -5], [0, 1], [20, 21])
    assert len(states) == 1
    assert [float(t[0, 0]) for t in _held(archive, states)] == [12.0]


def test_a_checkpoint_holds_no_states_and_the_run_then_re_simulates():
    archive, states = _archive(), EliteStates()
    _add(archive, states, [1], [1], [1], [7])
    restored = pickle.loads(pickle.dumps(states))
    assert len(restored) == 0 and not restored.complete
    assert _held(archive, restored) is None
    assert states.batch(np.array([], dtype=np.int64)) is None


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
