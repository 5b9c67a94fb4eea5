"""The plots of a run: what their colour bars say and what lies on top."""

from __future__ import annotations

import numpy as np
import pytest

import lfbd
from lfbd.cli import main
from lfbd.views import _plots as plots
from tests.helpers import copy_run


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
