"""The archive views: what each panel shows is the archive's own data."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from matplotlib.collections import PathCollection, QuadMesh

import lfbd
from lfbd.cli._main import main
from lfbd.views import _archive_views as archive_views
from tests.helpers import one_line_exit_2

SMALL = ["evaluations=1000", "initial_samples=500", "batch_size=500"]


def _run(tmp_path_factory, name, *overrides):
    return lfbd.run(
        "planning-multimodal",
        overrides=[*SMALL, "encoder.n_components=6", *overrides],
        out=tmp_path_factory.mktemp("views") / name,
        progress=False,
    )


@pytest.fixture(scope="module")
def hashed(tmp_path_factory):
    return _run(tmp_path_factory, "hashed", "encoder.m=3")


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    return _run(tmp_path_factory, "grid", "encoder.m=3", "archive.name=grid")


def _meshes(figure) -> list[QuadMesh]:
    """The panels' meshes (not the colour bars')."""
    return [
        c
        for ax in figure.axes
        if ax.get_label() != "<colorbar>"
        for c in ax.collections
        if isinstance(c, QuadMesh)
    ]


def test_occupancy_counts_each_value_at_each_position():
    codes = np.array([[0, 1], [0, -1], [2, 1]], dtype=float)
    counts = archive_views.code_occupancy(codes, np.array([-1, -1]), np.array([2, 2]))
    # rows: values -1, 0, 1, 2; columns: positions
    np.testing.assert_array_equal(counts, [[0, 1], [2, 0], [0, 2], [1, 0]])


def test_a_hashed_archive_shows_its_code_space(hashed):
    figure = archive_views.archive_figure(hashed, colour="log_likelihood")
    data = hashed.archive.data()
    (occupancy,) = _meshes(figure)  # no heatmap: a hashed archive has no cells
    space = hashed.encoder.measure_space
    expected = archive_views.code_occupancy(data["measures"], space.low, space.high)
    np.testing.assert_array_equal(occupancy.get_array().filled(0), expected)
    (points,) = [
        c for ax in figure.axes for c in ax.collections if isinstance(c, PathCollection)
    ]
    shown = np.sort(points.get_array())
    assert len(shown) == min(len(data["objective"]), archive_views.MAX_EMBEDDED)
    assert np.isin(shown, data["log_likelihood"]).all()


def test_a_grid_heatmap_shows_the_best_elite_of_each_projected_cell(grid):
    figure = archive_views.archive_figure(grid, dims=(2, 0))
    heatmap = _meshes(figure)[0]
    data = grid.archive.data()
    space = grid.encoder.measure_space
    cells = np.rint(data["measures"][:, [2, 0]] - space.low[[2, 0]]).astype(int)
    best = np.full(tuple(space.values_per_dim[[2, 0]]), np.nan)
    for (i, j), value in zip(cells, data["objective"], strict=True):
        best[i, j] = value if np.isnan(best[i, j]) else max(best[i, j], value)
    # ribs draws the grid with the second dimension along y: rows are dim 0.
    np.testing.assert_allclose(
        np.ma.filled(heatmap.get_array(), np.nan).reshape(best.T.shape), best.T
    )


def test_unknown_colours_and_bad_dims_are_one_sentence(grid):
    with pytest.raises(ValueError, match="colour 'cost' is not an elite field"):
        archive_views.archive_figure(grid, colour="cost")
    with pytest.raises(ValueError, match=r"two distinct measure dimensions in 0..2"):
        archive_views.archive_figure(grid, dims=(1, 1))


def test_the_command_draws_the_archive_and_refuses_bad_dims(grid, capsys):
    assert main(["plot", str(grid.path), "--kind", "archive", "--colour", "valid"]) == 0
    assert (grid.path / "archive.png").stat().st_size > 10_000
    one_line_exit_2(
        ["plot", str(grid.path), "--kind", "archive", "--dims", "0", "7"],
        capsys,
        "dims must be two distinct measure dimensions",
    )


def test_a_sweeps_growth_has_one_line_per_run(hashed, grid, tmp_path):
    for cell, run in (("hashed", hashed), ("grid", grid)):
        shutil.copytree(run.path, tmp_path / "runs" / cell / "seed0")
    metrics = archive_views.sweep_metrics(tmp_path)
    assert list(metrics) == ["grid/seed0", "hashed/seed0"]
    figure = archive_views.growth_figure(metrics)
    qd_lines = figure.axes[2].get_lines()
    assert [line.get_label() for line in qd_lines] == list(metrics)
    np.testing.assert_array_equal(
        qd_lines[1].get_ydata(), hashed.metrics["qd_score"].to_numpy()
    )
    (path,) = lfbd.plot(tmp_path, kind="growth")
    assert path == tmp_path / "archive_growth.png"


def test_growth_of_a_folder_without_runs_is_one_sentence(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"holds no run with a metrics\.csv"):
        lfbd.plot(tmp_path, kind="growth")


def test_a_two_dimensional_grid_is_ribs_own_heatmap(tmp_path_factory):
    run = _run(tmp_path_factory, "grid2", "encoder.m=2", "archive.name=grid")
    figure = archive_views.archive_figure(run, colour="valid")
    heatmap = _meshes(figure)[0]
    data = run.archive.data()
    expected = np.full(run.archive.cells, np.nan)
    expected[data["index"]] = data["valid"]
    shown = np.ma.filled(heatmap.get_array(), np.nan).reshape(run.archive.dims[::-1])
    np.testing.assert_array_equal(shown.T.ravel(), expected)


def _embedding_legend(figure):
    (ax,) = [ax for ax in figure.axes if "placed by code distance" in ax.get_title()]
    return ax, ax.get_legend()


def test_the_embedding_is_coloured_by_mode_by_default(hashed):
    figure = archive_views.archive_figure(hashed)
    _, legend = _embedding_legend(figure)
    embedded = archive_views.embedded_elites(len(hashed.archive))
    modes = archive_views.elite_modes(hashed, embedded)
    names, counts = np.unique(modes, return_counts=True)
    assert legend.get_title().get_text() == "mode"
    assert [t.get_text() for t in legend.get_texts()] == [
        f"{name} ({count})" for name, count in zip(names, counts, strict=True)
    ]
    assert len(names) == 2 and sum(counts) == len(embedded)


def test_mode_colours_a_grid_heatmap_and_needs_an_environment_with_modes(
    grid, monkeypatch
):
    figure = archive_views.archive_figure(grid, colour="mode")
    heatmap = _meshes(figure)[0]
    shown = np.ma.compressed(heatmap.get_array())
    assert len(shown) and set(np.unique(shown)) <= {0.0, 1.0}  # one value per mode
    figure.canvas.draw()
    (bar,) = [ax for ax in figure.axes if ax.get_ylabel() == "mode"]
    assert [t.get_text() for t in bar.get_yticklabels()] == ["above", "below"]
    monkeypatch.setattr(grid.environment, "modes", lambda trajectories: None)
    with pytest.raises(ValueError, match="environment 'planning' labels no modes"):
        archive_views.archive_figure(grid, colour="mode")
    # By default, an environment without modes colours the embedding by objective.
    _, legend = _embedding_legend(archive_views.archive_figure(grid))
    assert legend is None
