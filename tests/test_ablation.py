"""Ablation sweeps: tables, resumption, skipped and failed cells."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from lfbd.cli._main import main
from lfbd.config._tree import ConfigError
from lfbd.sweeps._ablation import load_sweep, plan, run_sweep
from lfbd.sweeps._plan import sweep_names

TINY = "{evaluations: 600, initial_samples: 300, batch_size: 300, plots: false}"


@pytest.fixture
def sweep_file(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(
        f"""
name: tiny
base: planning-lower
grid:
  encoder.n_components: [6, 8]
cells:
  - {{label: missing-plugin, environment: {{name: no-such-environment}}}}
  - {{label: broken, environment: {{name: "tests.helpers:FailingPlanningEnvironment",
                                   fail_at: 0}}}}
seeds: [0, 1]
set: {TINY}
metrics: [total_solutions, valid_solutions, nearest_valid_mean]
"""
    )
    return path


def test_sweep_runs_tabulates_and_resumes(sweep_file, tmp_path):
    out = tmp_path / "out"
    sweep = load_sweep(sweep_file)
    lines: list[str] = []
    results = run_sweep(sweep, out=out, log=lines.append, allow_import_targets=True)
    assert len(results) == 8
    by_cell = results.groupby("cell")["status"].agg(set).to_dict()
    assert by_cell == {
        "n_components=6": {"done"},
        "n_components=8": {"done"},
        "missing-plugin": {"skipped"},
        "broken": {"failed"},
    }
    assert (
        results[results.cell == "broken"]["error"]
        .str.contains("simulator exploded")
        .all()
    )
    assert (
        results[results.cell == "missing-plugin"]["error"]
        .str.contains("no-such-environment")
        .all()
    )

    csv = pd.read_csv(out / "results.csv")
    table = (out / "table.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| n_components")]
    assert len(rows) == 2
    for label, line in zip(["n_components=6", "n_components=8"], rows, strict=True):
        values = csv[(csv.cell == label) & (csv.status == "done")]["total_solutions"]
        mean, std = (float(v) for v in line.split(" | ")[2].split(" ± "))
        assert mean == pytest.approx(values.mean(), abs=0.01)
        assert std == pytest.approx(np.std(values), abs=0.01)
    assert "missing-plugin" in table and "skipped" in table
    assert (out / "total_solutions.png").is_file()
    nested = csv["analysis.coverage.nearest_valid_mean"].dropna()
    assert len(nested) == 4

    again: list[str] = []
    second = run_sweep(sweep, out=out, log=again.append, allow_import_targets=True)
    assert sum("already done" in line for line in again) == 4
    pd.testing.assert_series_equal(
        second[second.status == "done"]["total_solutions"].reset_index(drop=True),
        results[results.status == "done"]["total_solutions"].reset_index(drop=True),
    )


def test_plan_and_dry_run(sweep_file, tmp_path, capsys):
    sweep = load_sweep(sweep_file)
    planned = plan(sweep, tmp_path, seeds=[5])
    assert [p.seed for p in planned] == [5, 5, 5, 5]
    assert planned[0].path == tmp_path / "runs" / "n_components=6" / "seed5"
    assert (
        main(
            [
                "ablate",
                str(sweep_file),
                "--dry-run",
                "--seeds",
                "0",
                "1",
                "--out",
                str(tmp_path / "x"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    # The dry run resolves each cell's config: what would not run says why.
    assert "8 runs, 4 to run" in out
    assert "missing-plugin seed 0" in out and "(skipped: " in out
    assert "no-such-environment" in out
    assert "broken seed 1" in out and "(failed: " in out
    assert not (tmp_path / "x").exists()


def test_shipped_sweeps_load_and_plan():
    names = sweep_names()
    assert {
        "encodings",
        "timing",
        "gmm-components",
        "archives",
        "emitters",
        "highway-encodings",
        "highway-standardize",
        "highway-direct",
        "paper-planning",
    } <= set(names)
    for name in names:
        sweep = load_sweep(name)
        assert len(plan(sweep)) == len(sweep.cell_overrides()) * len(sweep.seeds)
    # Tables 2-3: 3 encodings (top-m, + likelihood, VAE) x 3 demo sets x 3 seeds.
    assert len(plan(load_sweep("encodings"))) == 27
    assert len(plan(load_sweep("paper-planning"))) == 36
    # The highway rows on the twin, standardised, and one row on highway-env itself.
    assert len(plan(load_sweep("highway-encodings"))) == 18
    assert len(plan(load_sweep("highway-standardize"))) == 18
    assert len(plan(load_sweep("highway-direct"))) == 3


def test_bad_sweeps(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\ngrid: {encoder.m: [1]}\nseedz: [1]\n")
    with pytest.raises(ConfigError, match="sweep key 'seedz'"):
        load_sweep(bad)
    bad.write_text("name: x\ngrid: {encoder.m: [1]}\n")
    with pytest.raises(ConfigError, match="names no `experiment`"):
        load_sweep(bad)
    bad.write_text("")
    with pytest.raises(ConfigError, match=r"Sweep file .*bad.yaml.* is empty"):
        load_sweep(bad)
    bad.write_text("- a list\n")
    with pytest.raises(ConfigError, match="must hold a mapping"):
        load_sweep(bad)
    with pytest.raises(ConfigError, match="neither a sweep file nor a shipped sweep"):
        load_sweep("no-such-sweep")


@pytest.mark.slow
def test_parallel_runs_give_the_same_results(tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text(
        f"name: two\nbase: planning-upper\ngrid: {{encoder.n_components: [6, 8]}}\n"
        f"seeds: [3]\nset: {TINY}\n"
    )
    sweep = load_sweep(path)
    serial = run_sweep(sweep, out=tmp_path / "serial", log=lambda _: None)
    parallel = run_sweep(
        sweep, out=tmp_path / "parallel", parallel=2, log=lambda _: None
    )
    assert (parallel["status"] == "done").all()
    pd.testing.assert_series_equal(
        serial["total_solutions"], parallel["total_solutions"]
    )


def test_ablate_exits_non_zero_listing_failed_and_skipped_runs(
    sweep_file, tmp_path, capsys
):
    code = main(
        [
            "ablate",
            str(sweep_file),
            "--seeds",
            "0",
            "--out",
            str(tmp_path),
            "--allow-import-targets",
        ]
    )
    captured = capsys.readouterr()
    assert code == 1
    assert "2 done" in captured.out
    # The end line says where the results are.
    assert f"the table is {tmp_path / 'table.md'}" in captured.out
    assert str(tmp_path / "results.csv") in captured.out
    err = captured.err
    assert "missing-plugin seed 0 skipped: " in err
    assert "broken seed 0 failed: " in err and "simulator exploded" in err


@pytest.mark.slow
def test_parallel_workers_share_the_cores():
    """Each of N sweep processes gets cores // N numba and BLAS threads."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from lfbd.utils._threads import limit_threads

    with ProcessPoolExecutor(
        1, mp_context=get_context("spawn"), initializer=limit_threads, initargs=(1,)
    ) as pool:
        numba_threads, blas = pool.submit(_thread_counts).result()
    assert numba_threads == 1
    assert all(n == 1 for n in blas)


def _thread_counts():
    import numba
    import numpy  # noqa: F401 - loads the BLAS whose pool is checked
    from threadpoolctl import threadpool_info

    return numba.get_num_threads(), [i["num_threads"] for i in threadpool_info()]


def _import_numba_then_limit_and_compile():
    import numba
    import numpy as np

    from lfbd.utils._threads import limit_threads

    limit_threads(1)

    # A fresh parallel function (never cached): compiling it reloads numba's
    # config, which refused a NUMBA_NUM_THREADS changed after numba's import.
    @numba.njit(parallel=True)
    def total(values):
        result = 0.0
        for i in numba.prange(len(values)):
            result += values[i]
        return result

    return numba.get_num_threads(), total(np.ones(100))


@pytest.mark.slow
def test_thread_limits_work_when_numba_is_already_imported():
    """A sweep worker that imported numba before its initializer ran (unpickling a
    sweep can) still compiles parallel kernels, on one thread."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        threads, total = pool.submit(_import_numba_then_limit_and_compile).result()
    assert (threads, total) == (1, 100.0)


def test_a_sweep_files_demo_path_resolves_from_its_folder(tmp_path, monkeypatch):
    from lfbd.sweeps._plan import resolve

    (tmp_path / "sweep.yaml").write_text(
        "name: mine\nbase: planning-lower\n"
        "cells: [{label: own, demos.path: demos.npz}, {label: env}]\n"
        "set: {callbacks: [{name: tensorboard, log_dir: tb}]}\n"
    )
    sweep = load_sweep(tmp_path / "sweep.yaml")
    monkeypatch.chdir(tmp_path.parent)
    own, env = (resolve(sweep, p) for p in plan(sweep, seeds=[0]))
    assert own.demos.path == str(tmp_path / "demos.npz")
    assert env.demos is None
    assert own.callbacks[0].kwargs["log_dir"] == "tb"  # inside the run folder


def test_ablate_from_python_takes_a_sweeps_name(tmp_path):
    import lfbd

    results = lfbd.ablate(
        "gmm-components",
        out=tmp_path,
        seeds=[0],
        overrides=["evaluations=600", "initial_samples=300", "batch_size=300"],
    )
    assert set(results["status"]) == {"done"} and len(results) == 3
