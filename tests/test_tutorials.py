"""The quickstart and every tutorial page run as written, in a copy of the docs.

A page (``docs/quickstart.md``, ``docs/tutorials/*.md``) marks the commands to run as
```` ```bash ```` blocks (commands not to run, such as ``pip install``, are
```` ```console ````); they run in order in one shell from a scratch folder holding a
copy of ``docs/``, as a reader in a clone would run them. Then its ```` ```python ````
blocks run, in order, as one script in the same folder; a block that only includes a
file (``--8<--``) shows a file that the commands run or install, and is not run twice.
``<!-- tutorial-produces: PATH ... -->`` lists the files the commands must leave.

Pages run at the budgets written on them: test budgets of seconds, each page saying
how to run the full one (the paper's budgets are ``lfbd reproduce``'s and the
benchmarks').
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import matplotlib
import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
PAGES = [ROOT / "docs" / "quickstart.md", *TUTORIALS]
BASH_BLOCK = re.compile(r"^```bash\n(.*?)^```", re.S | re.M)
PYTHON_BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
INCLUDE = re.compile(r'^--8<-- "[^"]+"$')
PRODUCES = re.compile(r"<!-- tutorial-produces: (.*?) -->")

pytestmark = pytest.mark.slow

#: Pages that start a Ray of their own: they run on the xdist worker of the Ray tests.
ON_RAY = {"scaling", "cluster-sweeps"}
#: Pages that draw the same 10^4 CVT centroids (K = 20, m = 6, seed 0): one worker
#: runs them in turn, so the second reads them from the session's cache.
SAME_CENTROIDS = {"own-demos", "reproducing"}
#: Pages that take longer than the suite's default limit (measured on the 2-core
#: machine, beside the other xdist worker): the quickstart runs the README's main job
#: at its full 10^5 evaluations, three searches over its ~55 000 elites and a
#: highway search; reproducing draws four sets of 10^4 CVT centroids when the cache
#: is cold; Reacher needs its 2 × 10^4 episodes to find both ways (the page says
#: why); behaviour cloning trains three torch policies; cluster-sweeps starts an
#: embedded Ray twice.
LIMIT_S = {
    "quickstart": 300,
    "reproducing": 300,
    "reacher": 300,
    "behaviour-cloning": 300,
    "cluster-sweeps": 300,
}


def _page_param(page: Path):
    marks = [pytest.mark.timeout(LIMIT_S.get(page.stem, 120))]
    if page.stem in ON_RAY:
        marks.append(pytest.mark.xdist_group("ray"))
    if page.stem in SAME_CENTROIDS:
        marks.append(pytest.mark.xdist_group("cvt-centroids"))
    return pytest.param(page, id=page.stem, marks=marks)


def commands(page: Path) -> str:
    return "\n".join(BASH_BLOCK.findall(page.read_text()))


def python_snippets(page: Path) -> str:
    """The page's own Python, in order (blocks that include a file left out)."""
    blocks = PYTHON_BLOCK.findall(page.read_text())
    return "\n".join(b for b in blocks if not INCLUDE.match(b.strip()))


def test_python_snippets_are_found():
    quickstart = python_snippets(ROOT / "docs" / "quickstart.md")
    assert "lfbd.run(" in quickstart and "--8<--" not in quickstart
    assert python_snippets(ROOT / "docs" / "tutorials" / "own-demos.md") == ""


@pytest.mark.parametrize("page", [_page_param(p) for p in PAGES])
def test_tutorial_commands_run(page, tmp_path):
    script = commands(page)
    if not script:
        pytest.skip(f"{page.name} has no bash block")
    snippet = python_snippets(page)
    if snippet:
        (tmp_path / ".page_snippets.py").write_text(snippet)
        script += "\npython .page_snippets.py"
    shutil.copytree(
        ROOT / "docs",
        tmp_path / "docs",
        ignore=shutil.ignore_patterns("runs", "demos.npz", "*.egg-info", "__pycache__"),
    )
    shutil.copytree(ROOT / "benchmarks", tmp_path / "benchmarks")
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    env["MPLBACKEND"] = "Agg"
    # A reader's fresh home folder: no Ray token, config or cache left by other runs
    # (the session's caches stay where conftest put them, through their variables).
    env["MPLCONFIGDIR"] = matplotlib.get_configdir()  # its font cache, not rebuilt
    env["HOME"] = str(tmp_path / "home")
    (tmp_path / "home").mkdir()
    result = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", script],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, (
        f"{page.name}: the commands failed\n{result.stdout[-3000:]}\n"
        f"{result.stderr[-3000:]}"
    )
    for listed in PRODUCES.findall(page.read_text()):
        for path in listed.split():
            assert (tmp_path / path).is_file(), f"{page.name}: no {path}"


def test_a_page_s_test_command_not_run_is_in_the_suite():
    """The encoder tutorial shows ``pytest docs/examples/lfbd-kmeans/tests`` without
    running it: the suite's own ``testpaths`` hold that folder."""
    page = (ROOT / "docs" / "tutorials" / "own-encoder.md").read_text()
    assert "python -m pytest -q docs/examples/lfbd-kmeans/tests" in page
    assert "pytest" not in commands(ROOT / "docs" / "tutorials" / "own-encoder.md")
    testpaths = (ROOT / "pyproject.toml").read_text().split("testpaths = [")[1]
    assert '"docs/examples/lfbd-kmeans/tests",' in testpaths.split("]")[0]


def test_every_tutorial_page_is_in_the_site_navigation():
    nav = (ROOT / "mkdocs.yml").read_text()
    for page in TUTORIALS:
        assert f"tutorials/{page.name}" in nav


def test_every_cli_command_has_a_section_on_the_cli_page():
    from lfbd.cli._parser import build_parser
    from lfbd.registry import _plugins as plugins

    parser = build_parser()
    commands_action = next(a for a in parser._actions if a.choices)
    page = (ROOT / "docs" / "cli.md").read_text()
    from_plugins = set(plugins.available("commands"))
    for command in set(commands_action.choices) - from_plugins:
        assert f"<!-- lfbd-help: {command} -->" in page, command
