"""HashedArchive against a plain-dict reference and inside ribs' own Scheduler."""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ribs.archives import GridArchive
from ribs.emitters import EvolutionStrategyEmitter, GaussianEmitter
from ribs.schedulers import Scheduler

from lfbd.archives import HashedArchive

EXTRA = {"valid": ((), np.bool_), "log_likelihood": ((), np.float64)}


def make_archive(measure_dim=2, **kwargs):
    return HashedArchive(
        solution_dim=3,
        measure_dim=measure_dim,
        lower_bounds=[-1] * measure_dim,
        upper_bounds=[30] * measure_dim,
        extra_fields=EXTRA,
        seed=0,
        **kwargs,
    )


class DictArchive:
    """Reference MAP-Elites archive: code tuple -> (objective, solution)."""

    def __init__(self):
        self.cells = {}

    def add(self, solutions, objectives, measures):
        before = dict(self.cells)
        status = []
        for s, o, m in zip(solutions, objectives, measures, strict=True):
            key = tuple(m)
            old = before.get(key)
            status.append(0 if old is not None and o <= old[0] else 1 if old else 2)
            current = self.cells.get(key)
            if current is None or o > current[0]:
                self.cells[key] = (o, tuple(s))
        return np.array(status)


batches = st.lists(
    st.tuples(
        st.integers(min_value=1, max_value=30),  # batch size
        st.integers(min_value=0, max_value=2**31 - 1),  # seed of the batch
    ),
    min_size=1,
    max_size=6,
)


@settings(max_examples=60, deadline=None)
@given(batches)
def test_matches_dict_reference_under_random_batches(batch_specs):
    archive, reference = make_archive(initial_capacity=2), DictArchive()
    for size, seed in batch_specs:
        rng = np.random.default_rng(seed)
        solutions = rng.normal(size=(size, 3))
        # Few distinct objectives and codes, so that ties and collisions happen.
        objectives = rng.integers(0, 4, size).astype(float)
        measures = rng.integers(-1, 3, size=(size, 2)).astype(float)
        info = archive.add(
            solutions,
            objectives,
            measures,
            valid=np.ones(size, bool),
            log_likelihood=np.zeros(size),
        )
        np.testing.assert_array_equal(
            info["status"], reference.add(solutions, objectives, measures)
        )
    data = archive.data()
    stored = {
        tuple(m): (o, tuple(s))
        for m, o, s in zip(
            data["measures"], data["objective"], data["solution"], strict=True
        )
    }
    assert stored == reference.cells
    assert len(archive) == len(reference.cells)
    assert archive.stats.num_elites == len(reference.cells)
    assert archive.stats.qd_score == pytest.approx(
        sum(v[0] for v in reference.cells.values())
    )


def test_same_statuses_and_values_as_grid_archive():
    rng = np.random.default_rng(3)
    grid = GridArchive(
        solution_dim=3, dims=[5, 5], ranges=[(-0.5, 4.5)] * 2, extra_fields=EXTRA
    )
    hashed = make_archive()
    for _ in range(5):
        solutions = rng.normal(size=(50, 3))
        objectives = rng.normal(size=50)
        measures = rng.integers(0, 5, size=(50, 2)).astype(float)
        fields = {"valid": rng.random(50) > 0.5, "log_likelihood": rng.normal(size=50)}
        a = grid.add(solutions, objectives, measures, **fields)
        b = hashed.add(solutions, objectives, measures, **fields)
        np.testing.assert_array_equal(a["status"], b["status"])
        np.testing.assert_allclose(a["value"], b["value"])
    assert len(grid) == len(hashed)
    assert grid.stats.qd_score == pytest.approx(hashed.stats.qd_score)
    assert grid.stats.obj_max == hashed.stats.obj_max


def test_ties_in_a_batch_go_to_the_first():
    archive = make_archive()
    archive.add(
        [[1, 1, 1], [2, 2, 2]],
        [1.0, 1.0],
        [[0, 0], [0, 0]],
        valid=[True, False],
        log_likelihood=[0.0, 0.0],
    )
    occupied, elite = archive.retrieve_single([0, 0])
    assert occupied
    np.testing.assert_array_equal(elite["solution"], [1, 1, 1])
    assert elite["valid"]


def test_storage_grows_with_cells_only():
    archive = make_archive(initial_capacity=4)
    measures = np.arange(20, dtype=float)[:, None].repeat(2, axis=1)
    archive.add(
        np.zeros((20, 3)),
        np.zeros(20),
        measures,
        valid=np.ones(20, bool),
        log_likelihood=np.zeros(20),
    )
    assert len(archive) == 20
    assert archive.capacity == 32


def test_retrieve_unknown_and_known_codes():
    archive = make_archive()
    archive.add([[1, 2, 3]], [5.0], [[1, 2]], valid=[True], log_likelihood=[-1.0])
    occupied, data = archive.retrieve([[1, 2], [2, 1]])
    np.testing.assert_array_equal(occupied, [True, False])
    assert data["objective"][0] == 5.0 and np.isnan(data["objective"][1])
    assert data["index"][1] == -1
    np.testing.assert_array_equal(archive.index_of([[1, 2], [2, 1]]), [0, -1])


def test_negative_zero_is_the_same_cell():
    archive = make_archive()
    archive.add(
        [[0, 0, 0], [1, 1, 1]],
        [1.0, 2.0],
        [[0.0, 1.0], [-0.0, 1.0]],
        valid=[True, True],
        log_likelihood=[0.0, 0.0],
    )
    assert len(archive) == 1


def test_stats_coverage_uses_number_of_possible_codes():
    archive = make_archive(n_cells=100, qd_score_offset=-10.0)
    archive.add(
        [[0, 0, 0], [1, 1, 1]],
        [1.0, 2.0],
        [[0, 1], [1, 0]],
        valid=[True, True],
        log_likelihood=[0.0, 0.0],
    )
    assert archive.stats.coverage == pytest.approx(0.02)
    assert archive.stats.qd_score == pytest.approx(3.0 + 20.0)
    assert archive.stats.obj_mean == pytest.approx(1.5)
    assert archive.best_elite["objective"] == 2.0


def test_pandas_data_and_pickling():
    archive = make_archive()
    archive.add(
        np.eye(3),
        [1.0, 2.0, 3.0],
        [[0, 0], [0, 1], [1, 0]],
        valid=[True, False, True],
        log_likelihood=[-1.0, -2.0, -3.0],
    )
    frame = archive.data(return_type="pandas")
    assert {
        "solution_0",
        "objective",
        "measures_1",
        "valid",
        "log_likelihood",
        "index",
    } <= set(frame.columns)
    assert len(frame) == 3
    again = pickle.loads(pickle.dumps(archive))
    np.testing.assert_array_equal(again.data("objective"), archive.data("objective"))
    again.add([[9, 9, 9]], [9.0], [[5, 5]], valid=[True], log_likelihood=[0.0])
    assert len(again) == 4 and len(archive) == 3


def test_clear_empties():
    archive = make_archive()
    archive.add([[0, 0, 0]], [1.0], [[0, 0]], valid=[True], log_likelihood=[0.0])
    archive.clear()
    assert archive.empty and len(archive) == 0 and archive.stats.num_elites == 0
    with pytest.raises(IndexError):
        archive.sample_elites(1)


def test_rejects_non_finite_measures():
    with pytest.raises(ValueError, match="measures"):
        make_archive().add(
            [[0, 0, 0]], [1.0], [[np.nan, 0]], valid=[True], log_likelihood=[0.0]
        )


@pytest.mark.parametrize("code", [[0.5, 1.0], [31.0, 0.0], [-2.0, 0.0]])
def test_adding_a_code_outside_the_discrete_space_is_named(code):
    with pytest.raises(ValueError, match=r"measures\[1\] = .* is not a code"):
        make_archive().add(
            [[0, 0, 0], [1, 1, 1]],
            [1.0, 1.0],
            [[0.0, 0.0], code],
            valid=[True, True],
            log_likelihood=[0.0, 0.0],
        )


def test_retrieving_a_code_outside_the_space_finds_nothing():
    archive = make_archive()
    archive.add([[0, 0, 0]], [1.0], [[0, 0]], valid=[True], log_likelihood=[0.0])
    occupied, _ = archive.retrieve([[0.5, 0.0], [99.0, 0.0], [0.0, 0.0]])
    np.testing.assert_array_equal(occupied, [False, False, True])


def test_bounds_must_be_integers_and_fit_an_int64_key():
    with pytest.raises(ValueError, match="must be integers"):
        HashedArchive(
            solution_dim=1, measure_dim=1, lower_bounds=[0.5], upper_bounds=[3]
        )
    with pytest.raises(ValueError, match="more than an int64 key"):
        HashedArchive(
            solution_dim=1,
            measure_dim=20,
            lower_bounds=[0] * 20,
            upper_bounds=[99] * 20,
        )


def _sphere_measures(solutions):
    return np.floor(np.clip(solutions[:, :2], -2, 2) * 2)


@pytest.mark.parametrize("emitter_kind", ["gaussian", "cma-me"])
def test_driven_by_ribs_scheduler(emitter_kind):
    archive = HashedArchive(
        solution_dim=4,
        measure_dim=2,
        lower_bounds=[-4, -4],
        upper_bounds=[4, 4],
        extra_fields=EXTRA,
        seed=1,
    )
    if emitter_kind == "gaussian":
        emitters = [
            GaussianEmitter(archive, sigma=0.3, x0=np.zeros(4), batch_size=20, seed=2)
        ]
    else:
        emitters = [
            EvolutionStrategyEmitter(
                archive, x0=np.zeros(4), sigma0=0.5, batch_size=20, seed=2
            )
        ]
    scheduler = Scheduler(archive, emitters)
    for _ in range(30):
        solutions = scheduler.ask()
        objective = -np.sum(solutions**2, axis=1)
        scheduler.tell(
            objective,
            _sphere_measures(solutions),
            valid=objective > -1,
            log_likelihood=objective,
        )
    assert len(archive) > 5
    data = archive.data()
    np.testing.assert_array_equal(data["measures"], _sphere_measures(data["solution"]))
    np.testing.assert_allclose(
        data["objective"], -np.sum(data["solution"] ** 2, axis=1)
    )


# -- behaviours pyribs' own archive tests expect (found by running them on this archive)


def small_archive(**kwargs):
    return HashedArchive(
        solution_dim=2,
        measure_dim=2,
        lower_bounds=[0, 0],
        upper_bounds=[9, 9],
        extra_fields={"valid": ((), np.bool_)},
        **kwargs,
    )


def test_clear_during_iteration_raises_like_ribs():
    archive = small_archive()
    archive.add(
        np.zeros((3, 2)), [1.0, 2.0, 3.0], [[0, 1], [1, 2], [2, 3]], valid=[1, 1, 0]
    )
    with pytest.raises(RuntimeError, match="modified with add\\(\\) or clear\\(\\)"):
        for _ in archive:
            archive.clear()
    assert len(archive) == 0 and archive.index_of([[0, 1]])[0] == -1
    archive.add(np.zeros((1, 2)), [5.0], [[4, 4]], valid=[1])
    assert len(archive) == 1 and archive.index_of_single([4, 4]) == 0


def test_index_of_single():
    archive = small_archive()
    archive.add(np.zeros((2, 2)), [1.0, 2.0], [[3, 3], [5, 6]], valid=[1, 0])
    assert archive.index_of_single([5, 6]) == archive.index_of([[5, 6]])[0] == 1
    assert archive.index_of_single([7, 7]) == -1  # a code without a cell
    with pytest.raises(ValueError, match="measures"):
        archive.index_of_single([[5, 6]])
    with pytest.raises(ValueError, match="finite"):
        archive.index_of_single([np.nan, 1])


def test_a_failed_add_changes_nothing():
    archive = small_archive()
    archive.add(np.zeros((1, 2)), [1.0], [[1, 1]], valid=[1])
    before = {name: arr.copy() for name, arr in archive.data().items()}
    with pytest.raises(Exception):  # noqa: B017 - whatever ribs raises for the field
        archive.add(np.zeros((2, 2)), [2.0, 3.0], [[2, 2], [3, 3]])  # no 'valid'
    assert archive.index_of([[2, 2], [3, 3]]).tolist() == [-1, -1]
    assert len(archive) == 1
    for name, arr in archive.data().items():
        np.testing.assert_array_equal(arr, before[name])
    archive.add(np.zeros((1, 2)), [2.0], [[2, 2]], valid=[0])
    assert archive.index_of_single([2, 2]) == 1  # numbering goes on as if it never was


def test_cells_stay_found_across_the_key_index_merges():
    """Enough new codes that the recent keys are merged into the main ones several
    times: every code keeps its first cell index, unknown codes give -1."""
    archive = make_archive(measure_dim=3)
    rng = np.random.default_rng(0)
    first_cell: dict[tuple, int] = {}
    merges = 0
    for _ in range(40):
        measures = rng.integers(-1, 31, size=(500, 3)).astype(float)
        main_before = len(archive._keys.main_keys)
        archive.add(
            rng.normal(size=(500, 3)),
            rng.normal(size=500),
            measures,
            valid=np.ones(500, bool),
            log_likelihood=np.zeros(500),
        )
        merges += len(archive._keys.main_keys) != main_before
        for code, cell in zip(
            map(tuple, measures), archive.index_of(measures), strict=True
        ):
            assert first_cell.setdefault(code, int(cell)) == int(cell)
    assert merges >= 2
    assert sorted(first_cell.values()) == list(range(len(archive)))
    unseen = next(
        c for c in np.ndindex(32, 32, 32) if tuple(np.array(c) - 1.0) not in first_cell
    )
    assert archive.index_of(np.array([unseen], dtype=float) - 1)[0] == -1


def test_a_checkpoint_from_before_the_two_part_key_index_is_read():
    archive = make_archive()
    archive.add(
        np.zeros((3, 3)),
        np.arange(3.0),
        np.array([[0, 0], [1, 2], [3, 4]], dtype=float),
        valid=np.ones(3, bool),
        log_likelihood=np.zeros(3),
    )
    state = dict(archive.__dict__)
    keys = state.pop("_keys")
    assert not len(keys.main_keys)  # three keys: all still in the recent part
    state["_sorted_keys"], state["_sorted_cells"] = keys.recent_keys, keys.recent_cells
    old = HashedArchive.__new__(HashedArchive)
    old.__setstate__(state)
    np.testing.assert_array_equal(old.index_of([[1, 2], [3, 4], [5, 5]]), [1, 2, -1])
