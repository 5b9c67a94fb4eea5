"""``lfbd report``: one HTML file that loads offline in Chromium, with no JavaScript
error, and draws the archive's own data."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

import lfbd
from lfbd.cli._main import main
from lfbd.views import _report as report

pytest.importorskip("plotly")

# One xdist worker opens the site and the reports: one Chromium for the session.
pytestmark = pytest.mark.xdist_group("browser")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    result = lfbd.run(
        "planning-multimodal",
        overrides=["evaluations=1000", "initial_samples=500", "batch_size=500"],
        out=tmp_path_factory.mktemp("report") / "run",
        progress=False,
    )
    # writes search/likelihood-most.csv
    assert main(["search", str(result.path), "--likelihood", "most", "--n", "4"]) == 0
    return result


@pytest.fixture(scope="module")
def page_of(browser):
    """Opens a report file in Chromium; returns the page and its JavaScript errors."""
    pages = []

    def open_report(path):
        page = browser.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.on(
            "console",
            lambda message: message.type == "error" and errors.append(message.text),
        )
        # Nothing from the network: the file must hold all it needs.
        page.on(
            "request",
            lambda request: (
                request.url.startswith(("file:", "data:"))
                or errors.append(f"fetched {request.url}")
            ),
        )
        page.route(re.compile(r"^https?://"), lambda route: route.abort())
        page.goto(path.as_uri())
        page.wait_for_function("window.lfbdReport !== undefined")
        pages.append(page)
        return page, errors

    yield open_report
    for page in pages:
        page.close()


def test_the_report_is_one_file_with_its_data(run, tmp_path):
    path = report.write_report(run, tmp_path / "r.html")
    text = path.read_text()
    # Outside the inlined plotly.js, nothing names another file or address.
    page = re.sub(r"<script>.*?</script>", "", text, count=1, flags=re.S)
    assert not re.search(r"\b(src|href)=", page)
    data = re.search(r'id="lfbd-data">(.*?)</script>', text, re.S).group(1)
    assert len(json.loads(data)["elites"]["index"]) == len(run.archive)


def test_it_loads_without_errors_and_draws_the_archives_data(run, page_of):
    path = lfbd.views._report.write_report(run)
    assert path == run.path / "report.html"
    page, errors = page_of(path)
    assert errors == []
    archive = run.archive.data()
    drawn = page.evaluate("window.lfbdReport.drawn.length")
    assert drawn == len(archive["index"])
    # The elites panel: x the likelihood, y the objective, of the archive's elites.
    x, y = page.evaluate(
        "[document.getElementById('elites').data[0].x,"
        " document.getElementById('elites').data[0].y]"
    )
    np.testing.assert_allclose(
        np.sort(x), np.sort(archive["log_likelihood"]), atol=1e-4
    )
    np.testing.assert_allclose(np.sort(y), np.sort(archive["objective"]), atol=1e-4)
    # Highlighting an elite draws its re-simulated trajectory.
    states = run.valid_trajectories()
    valid_position = int(np.flatnonzero(archive["valid"])[0])
    page.evaluate(f"window.lfbdReport.highlight({valid_position})")
    highlighted = page.evaluate(
        "(() => { const d = document.getElementById('trajectories').data;"
        " const t = d[d.length - 1]; return [t.x, t.y]; })()"
    )
    np.testing.assert_allclose(np.array(highlighted).T, states[0][:, :2], atol=1e-4)
    assert "archive index" in page.inner_text("#details")
    assert "likelihood-most" in page.inner_text("#searches")


def test_the_filters_keep_what_they_say(run, page_of):
    page, errors = page_of(report.write_report(run))
    archive = run.archive.data()
    page.select_option("#filter-valid", "valid")
    assert page.evaluate("window.lfbdReport.drawn.length") == archive["valid"].sum()
    page.select_option("#filter-valid", "")
    page.select_option("#filter-search", "0")
    found = page.evaluate(
        "window.lfbdReport.drawn.map(i => window.lfbdReport.data.elites.index[i])"
    )
    searched = run.path / "search" / "likelihood-most.csv"
    expected = [int(line.split(",")[-1]) for line in searched.read_text().split()[1:]]
    assert sorted(found) == sorted(expected)
    modes = page.evaluate(
        "[...document.querySelectorAll('#filter-mode option')].map(o => o.value)"
    )
    assert set(modes) >= {"", "above", "below"}
    assert errors == []


def test_the_command_writes_it(run, tmp_path, capsys):
    out = tmp_path / "mailed.html"
    assert main(["report", str(run.path), "--out", str(out)]) == 0
    assert f"Wrote {out}" in capsys.readouterr().out
    assert out.stat().st_size > 3_000_000  # plotly.js is in it


def test_a_damaged_search_result_is_one_sentence(run, tmp_path, capsys):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(run.path, folder)
    (folder / "search" / "broken.csv").write_text('index,objective\n"x,1\n')
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "broken.csv' is not a readable search result" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("index", ["1e23", "-1", "2.5", "nan", "999999999"])
def test_a_search_result_naming_no_cell_of_the_archive_is_one_sentence(
    run, tmp_path, capsys, index
):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(run.path, folder)
    (folder / "search" / "planted.csv").write_text(f"index,objective\n{index},1\n")
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "planted.csv' is not a search result of this run" in err
    assert "not cell indices" in err and len(err.strip().splitlines()) == 1


MARKUP = (
    "<a href='http://127.0.0.1:9/link'>up</a>",
    '<span style="fill:url(http://127.0.0.1:9/x.svg#a)">down</span>',
)


def test_a_mode_label_from_the_run_folder_is_drawn_as_text(page_of, tmp_path):
    """A ``side_names`` label (a stranger's config) went into plotly's hover text,
    which plotly renders as markup: a link, and styles that fetch from outside."""
    result = lfbd.run(
        "planning-multimodal",
        overrides=[
            "evaluations=600",
            "initial_samples=500",
            "batch_size=100",
            f"environment.side_names={json.dumps(list(MARKUP))}",
        ],
        out=tmp_path / "run",
        progress=False,
    )
    page, errors = page_of(result.report())
    # What plotly is handed: the labels as entities, not tags.
    text = page.evaluate("document.getElementById('elites').data[0].text")
    assert any("&lt;a href=" in t or "&lt;span style=" in t for t in text)
    assert not any("<a" in t or "<span" in t for t in text)
    # What it draws when an elite is hovered: the label as text, no link.
    page.evaluate(
        """() => {
          const gd = document.getElementById('elites');
          Plotly.Fx.hover(gd, {xval: gd.data[0].x[0], yval: gd.data[0].y[0]});
        }"""
    )
    hover = page.locator("#elites .hovertext").first
    hover.wait_for(state="attached", timeout=10_000)
    shown = hover.text_content()
    assert "<a href=" in shown or "<span style=" in shown  # the label, as written
    assert hover.locator("a").count() == 0  # and no link
    assert not errors  # nothing fetched from outside the file


def test_the_sample_keeps_the_archives_make_up():
    rng = np.random.default_rng(1)
    valid = rng.random(20_000) < 0.31
    likelihood = np.where(valid, rng.normal(0, 1, 20_000), rng.normal(-3, 1, 20_000))
    likelihood[:50] = np.nan  # a stratum of its own
    drawn = report.stratified_sample(valid, likelihood, 1000, seed=3)
    assert len(np.unique(drawn)) == 1000
    # Largest remainder: each of the 11 valid strata is off by less than one.
    assert abs(valid[drawn].mean() - valid.mean()) < 11 / 1000
    tenths = np.nanquantile(likelihood, np.linspace(0, 1, 11))
    counts = np.histogram(likelihood[drawn], tenths)[0]
    assert np.all(np.abs(counts - 1000 * 0.1 * (1 - 50 / 20_000)) <= 2)
    assert np.array_equal(drawn, report.stratified_sample(valid, likelihood, 1000, 3))
    assert not np.array_equal(drawn, report.stratified_sample(valid, likelihood, 1000))
    assert list(report.stratified_sample(valid[:7], likelihood[:7], 1000)) == list(
        range(7)
    )


def test_search_results_are_drawn_in_addition_and_keep_the_valid_share(
    run, tmp_path, monkeypatch
):
    folder = tmp_path / "run"
    shutil.copytree(run.path, folder)
    shutil.rmtree(folder / "search")
    monkeypatch.setattr(report, "SAMPLE_SIZE", 200)
    before = report.report_data(lfbd.load_run(folder))
    search = ["search", str(folder), "--constraint", "planning-second-obstacle"]
    assert main(search) == 0
    after = report.report_data(lfbd.load_run(folder))
    (found,) = after["searches"]
    assert found["total"] >= 50  # enough results to have swamped a subset of 200
    for data in (before, after):
        elites = data["elites"]
        sampled = np.array(elites["sampled"])
        valid = np.array(elites["valid"])
        assert sampled.sum() == 200  # the same size whatever was searched
        assert abs(valid[sampled].mean() - data["valid_share"]) < 11 / 200
        assert 0.05 < data["valid_share"] < 0.95  # a sample could show both
    # The results are added, never in place of the sample; those not in it are
    # search results, and all of the search's first 100 are on the page.
    elites = after["elites"]
    index, sampled = np.array(elites["index"]), np.array(elites["sampled"])
    assert set(index[~sampled]) <= set(found["indices"]) <= set(index)
    assert len(found["indices"]) == min(found["total"], report.SEARCH_DRAWN)
    assert np.array_equal(
        index[sampled], np.array(before["elites"]["index"])[before["elites"]["sampled"]]
    )
