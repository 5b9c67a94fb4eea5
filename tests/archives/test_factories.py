"""Archives built from an encoder's measure space."""

import numpy as np
import pytest
from ribs.archives import CVTArchive, GridArchive

from lfbd.archives import HashedArchive, cvt, grid, hashed
from lfbd.encoders import MeasureSpace

EXTRA = {"valid": ((), np.bool_), "log_likelihood": ((), np.float64)}


def topm_space(k, m):
    import math

    return MeasureSpace(np.full(m, -1.0), np.full(m, k - 1.0), True, math.perm(k, m))


def test_grid_refuses_a_huge_top_m_code_and_says_how_much_memory():
    with pytest.raises(
        ValueError, match=r"8\.58e\+07 cells \(about \d+\.\d GiB\).*hashed"
    ):
        grid(solution_dim=6, measure_space=topm_space(20, 6), extra_fields=EXTRA)


def test_grid_puts_each_integer_code_value_in_its_own_cell():
    archive = grid(solution_dim=2, measure_space=topm_space(4, 2), extra_fields=EXTRA)
    assert isinstance(archive, GridArchive)
    assert archive.cells == 25
    codes = np.array([[c1, c2] for c1 in range(-1, 4) for c2 in range(-1, 4)], float)
    assert len(set(archive.index_of(codes).tolist())) == 25


def test_hashed_refuses_continuous_codes():
    space = MeasureSpace(np.zeros(3), np.ones(3), discrete=False)
    with pytest.raises(ValueError, match="continuous"):
        hashed(solution_dim=2, measure_space=space)


def test_hashed_coverage_counts_possible_codes():
    archive = hashed(
        solution_dim=2, measure_space=topm_space(20, 6), extra_fields=EXTRA
    )
    assert isinstance(archive, HashedArchive)
    assert archive.cells == 27_907_200


def test_cvt_over_the_code_box():
    archive = cvt(
        solution_dim=2,
        measure_space=topm_space(5, 2),
        extra_fields=EXTRA,
        centroids=50,
        samples=2000,
        seed=0,
    )
    assert isinstance(archive, CVTArchive)
    assert archive.cells == 50
    assert set(archive.field_list) >= {"valid", "log_likelihood"}
