"""The plots of a run: what their colour bars say and what lies on top."""

from __future__ import annotations

import numpy as np
import pytest

import lfbd
from lfbd.cli import main
from lfbd.views import _plots as plots
from tests.helpers import copy_run, one_line_exit_2


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return lfbd.run(
        "planning-lower",
        overrides=["evaluations=1000", "initial_samples=500", "batch_size=500"],
        out=tmp_path_factory.mktemp("plots") / "run",
        progress=False,
    )


def _colour_bar_labels(figure) -> list[str]:
    return [ax.get_ylabel() for ax in figure.axes if ax.get_label() == "<colorbar>"]


def test_the_colour_bars_name_the_encoders_score(run, monkeypatch):
    assert (
        _colour_bar_labels(plots.trajectory_figure(run))
        == ["average log-likelihood"] * 2
    )
    monkeypatch.setattr(run.encoder, "score_label", "ELBO per state", raising=False)
    assert _colour_bar_labels(plots.trajectory_figure(run)) == ["ELBO per state"] * 2


def test_a_search_plot_draws_the_best_on_top(run, tmp_path, monkeypatch):
    drawn = {}
    monkeypatch.setattr(
        plots, "save_figure", lambda figure, path: drawn.update(fig=figure)
    )
    best, worst = np.zeros((5, 2)), np.ones((5, 2))
    plots.plot_search(
        run.environment, [best, worst], tmp_path / "x.png", values=np.array([1.0, 9.0])
    )
    (lines,) = [
        c for c in drawn["fig"].axes[0].collections if c.get_array() is not None
    ]
    np.testing.assert_array_equal(lines.get_array(), [9.0, 1.0])  # last drawn: best
    np.testing.assert_array_equal(lines.get_segments()[-1], best)


@pytest.mark.parametrize(
    "name", ["$a^b^c$", "$" + "{" * 98 + "x" + "}" * 98 + "$"], ids=["math", "deep"]
)
def test_a_name_from_a_config_is_drawn_as_plain_text(finished_run, tmp_path, name):
    import yaml

    run = copy_run(finished_run, tmp_path / "run")
    config = yaml.safe_load((run / "config.yaml").read_text())
    (run / "config.yaml").write_text(yaml.safe_dump({**config, "name": name}))
    (run / "trajectories.png").unlink()
    assert main(["plot", str(run)]) == 0
    assert (run / "trajectories.png").stat().st_size > 10_000


def test_the_trajectory_figure_labels_its_axes_and_sizes(run):
    figure = plots.trajectory_figure(run)
    panels = [ax for ax in figure.axes if ax.get_label() != "<colorbar>"]
    assert [ax.get_xlabel() for ax in panels] == ["x (map units)"] * 3
    assert [ax.get_ylabel() for ax in panels] == ["y (map units)"] * 3
    # Panel C's point sizes have a legend: three sizes, titled, smallest first.
    legend = panels[2].get_legend()
    assert legend is not None and legend.get_title().get_text() == "likelihood"
    values = [float(t.get_text()) for t in legend.get_texts()]
    assert len(values) == 3 and values == sorted(values)
    sizes = [h.get_sizes()[0] for h in legend.legend_handles]
    assert sizes == sorted(sizes) and sizes[0] < sizes[-1]
    # One colour map means "more likely" in every likelihood figure.
    mapped = [
        c.get_cmap().name
        for ax in panels
        for c in ax.collections
        if c.get_array() is not None
    ]
    assert mapped and set(mapped) == {plots.LIKELIHOOD_CMAP}


def _drawn_search(monkeypatch) -> dict:
    drawn: dict = {}
    monkeypatch.setattr(
        plots, "save_figure", lambda figure, path: drawn.update(fig=figure)
    )
    return drawn


def test_each_search_figure_names_its_ranking(run, tmp_path, monkeypatch):
    folder = copy_run(run.path, tmp_path / "run")
    drawn = _drawn_search(monkeypatch)
    assert main(["search", str(folder), "--likelihood", "most", "--n", "3"]) == 0
    ax = drawn["fig"].axes[0]
    assert ax.get_title() == (
        "the 3 most likely valid elites, ranked by average log-likelihood"
    )
    (lines,) = [c for c in ax.collections if c.get_array() is not None]
    assert lines.get_cmap().name == plots.LIKELIHOOD_CMAP
    assert ax.get_xlabel() == "x (map units)"

    demos = folder / "demos.npz"
    argv = ["search", str(folder), "--match-demo", str(demos), "--demo", "demo_0001"]
    assert main([*argv, "--n", "2"]) == 0
    title = drawn["fig"].axes[0].get_title()
    assert title == (
        "2 elites closest to demos.npz [demo_0001]\nranked by the gmm-topm "
        "encoder's code distance; the query dashed"
    )
    assert (folder / "search" / "match-demo-demos-demo_0001.csv").is_file()


def test_the_demo_option_names_what_it_needs(run, capsys):
    demos = str(run.path / "demos.npz")
    one_line_exit_2(
        ["search", str(run.path), "--likelihood", "most", "--demo", "demo_0000"],
        capsys,
        "--demo demo_0000 picks the query of --match-demo; give --match-demo FILE too",
    )
    one_line_exit_2(
        ["search", str(run.path), "--match-demo", demos, "--demo", "demo_9"],
        capsys,
        "holds no array 'demo_9'; it holds demo_0000",
    )
    one_line_exit_2(
        ["search", str(run.path), "--match-demo", demos],
        capsys,
        "say which one to read (lfbd search: --demo NAME",
    )
