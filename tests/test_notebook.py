"""The notebook API: ``Run``'s rich display and methods, and the tutorial notebook
executed from top to bottom (nbclient, a real IPython kernel)."""

from __future__ import annotations

import numpy as np
import pytest

import lfbd
from lfbd.views._notebook import run_html
from tests.conftest import REPOSITORY

NOTEBOOK = REPOSITORY / "docs" / "notebooks" / "quickstart.ipynb"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return lfbd.run(
        "planning-multimodal",
        overrides=["evaluations=1000", "initial_samples=500", "batch_size=500"],
        out=tmp_path_factory.mktemp("notebook") / "run",
        progress=False,
    )


def test_a_run_displays_its_figures_and_trajectories(run):
    page = run._repr_html_()
    assert (
        f"<td style='text-align:left'>{run.summary['total_solutions']:,}</td>" in page
    )
    assert "data:image/png;base64," in page
    assert run._repr_html_() == page  # the figure is drawn once and kept


def test_a_run_shown_in_memory_names_no_folder(run):
    from dataclasses import replace

    assert "(in memory)" in run_html(replace(run, path=None))


@pytest.mark.parametrize(
    "field",
    [
        {"analysis": "x"},
        {"analysis": {"modes": {"valid_elites": [1, 2]}}},
        {"analysis": {"modes": "above"}},
        {"analysis": {"modes": {"valid_elites": {6: 3, "<b>": None}}}},
        {"pending": 5},
        {"evaluations": "<script>x</script>"},
    ],
)
def test_a_display_hook_shows_what_it_can_of_a_strange_summary(run, field):
    from dataclasses import replace

    strange = replace(run, summary={**run.summary, **field}, _figure_png=None)
    page = strange._repr_html_()
    assert "<table>" in page and "<script>" not in page and "<b>" not in page


def test_a_figure_that_cannot_be_drawn_leaves_the_table(run, monkeypatch):
    from dataclasses import replace

    def broken(_):
        raise RuntimeError("no figure")

    monkeypatch.setattr("lfbd.views._notebook.figure_png", broken)
    page = replace(run, _figure_png=None)._repr_html_()
    assert "<table>" in page and "data:image/png" not in page


def test_the_methods_do_what_the_commands_do(run):
    most = run.search(likelihood="most", n=3)
    assert list(most["index"]) == list(
        lfbd.views.search.by_likelihood(run, n=3)["index"]
    )
    closest = run.search(match_demo=run.demos[0], n=2)
    assert len(closest) == 2 and "distance" in closest
    there = run.search(constraint="planning-second-obstacle")
    expected = lfbd.views.search.by_constraint(run, "planning-second-obstacle")
    assert list(there["index"]) == list(expected["index"])
    assert run.analyse()["valid_elites"] == int(run.archive.data("valid").sum())
    (archive_png,) = run.plot(kind="archive")
    assert archive_png == run.path / "archive.png"
    exported = run.export()
    with np.load(exported, allow_pickle=False) as data:
        assert len(data["solution"]) == len(run.archive)


def test_the_methods_refuse_bad_queries_in_one_sentence(run):
    with pytest.raises(ValueError, match="exactly one of likelihood, match_demo"):
        run.search(likelihood="most", constraint="planning-second-obstacle")
    with pytest.raises(ValueError, match="likelihood must be 'most' or 'least'"):
        run.search(likelihood="high")
    with pytest.raises(ValueError, match="format must be 'npz' or 'minari'"):
        run.export("csv")


def test_the_top_level_has_the_commands():
    assert {"resume", "ablate", "load_sweep", "load_run", "plot"} <= set(dir(lfbd))
    assert lfbd.load_sweep("archives").name == "archives"


@pytest.mark.slow
def test_the_tutorial_notebook_runs_top_to_bottom(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(
        notebook, timeout=600, resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    outputs = {
        i: cell.outputs
        for i, cell in enumerate(notebook.cells)
        if cell.cell_type == "code"
    }
    shown = [o for cell in outputs.values() for o in cell if "data" in o]
    assert any("data:image/png" in o["data"].get("text/html", "") for o in shown)
    assert any("image/png" in o["data"] for o in shown)  # the archive figure
    assert (tmp_path / "runs" / "notebook" / "report.html").is_file()
    assert not [
        o for cell in outputs.values() for o in cell if o.get("output_type") == "error"
    ]
