"""``lfbd reproduce``: the checks can fail, the quick report holds, bad ids."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lfbd.cli import _main as cli
from lfbd.paper import _checks as paper
from lfbd.paper._checks import FINDINGS, four_mode_demos
from lfbd.paper._findings import RunSet

ROOT = Path(__file__).resolve().parents[1]


def _runs(totals: dict[str, list[int]]) -> RunSet:
    rows = [
        {"cell": cell, "seed": seed, "status": "done", "total_solutions": total}
        for cell, values in totals.items()
        for seed, total in enumerate(values)
    ]
    return RunSet(pd.DataFrame(rows), {})


def test_the_components_finding_holds_and_fails_with_the_numbers():
    (f4,) = [f for f in FINDINGS if f.id == "F4"]
    shrinking = {"gmm-K20": [900, 910], "gmm-K10": [500, 520], "gmm-K5": [90, 95]}
    assert f4.check(_runs(shrinking)).holds
    one_seed_off = {**shrinking, "gmm-K10": [500, 930]}  # K10 beats K20 in seed 1
    assert not f4.check(_runs(one_seed_off)).holds


def test_the_highway_likelihood_finding_needs_every_seed(monkeypatch):
    (f3,) = [f for f in FINDINGS if f.id == "F3"]
    # the archive sizes alone: each run's likelihood bins are read from its folder
    monkeypatch.setattr(paper, "_informative", lambda run: (True, {}))
    monkeypatch.setattr(RunSet, "run", lambda self, label, seed=0: None)
    totals = {
        **{f"highway-{s}": [100, 100, 100] for s in ("multimodal", "upper", "lower")},
        **{
            f"highway-{s}-likelihood": [110, 120, 101]
            for s in ("multimodal", "upper", "lower")
        },
    }
    runs = _runs(totals)
    runs.quick = True  # the planning half is read at the paper's budget only
    assert f3.check(runs).holds
    totals["highway-upper-likelihood"][2] = 100  # equal in one seed: not enlarged
    runs = _runs(totals)
    runs.quick = True
    assert not f3.check(runs).holds


def _rechecked_runs(disagreements: int, *, rechecked: bool = True) -> RunSet:
    """Full-budget runs of F3's cells: every likelihood run larger, each highway run
    with the shipped configs' re-check (``disagreements`` in seed 1 of one cell)."""
    rows = []
    for side in ("multimodal", "upper", "lower"):
        for suffix, total in (("", 100), ("-likelihood", 120)):
            for seed in range(3):
                row = {
                    "cell": f"highway-{side}{suffix}",
                    "seed": seed,
                    "status": "done",
                    "total_solutions": total,
                }
                if rechecked:
                    bad = seed == 1 and side == "upper" and suffix == ""
                    row |= {
                        "constraints.highway.elites": 2040,
                        "constraints.highway.valid_only_here": disagreements * bad,
                        "constraints.highway.disagreements": disagreements * bad,
                        "constraints.highway.disagreement_bound_95": 0.0015
                        + seed / 1e4,
                    }
                rows.append(row)
    for cell, total in (
        ("planning-multimodal-paper", 700),
        ("planning-multimodal-likelihood-paper", 380),
    ):
        rows += [
            {
                "cell": cell,
                "seed": seed,
                "status": "done",
                "total_solutions": total,
                # a constraint in another environment is no re-check
                "constraints.planning-second-obstacle.valid_only_here": 3,
            }
            for seed in range(3)
        ]
    return RunSet(pd.DataFrame(rows), {})


def test_the_highway_finding_needs_the_recheck_to_agree_at_the_papers_budget(
    monkeypatch,
):
    (f3,) = [f for f in FINDINGS if f.id == "F3"]
    monkeypatch.setattr(paper, "_informative", lambda run: (True, {}))
    monkeypatch.setattr(RunSet, "run", lambda self, label, seed=0: None)
    confirmed = f3.check(_rechecked_runs(0))
    assert confirmed.holds
    figures = confirmed.ours["validity re-checked in highway-env (every seed)"]
    assert figures["highway-upper"] == (
        "0 disagreements in 6,120 elites re-simulated; at most 0.17 % of the "
        "unchecked (95 %)"
    )
    assert not f3.check(_rechecked_runs(1)).holds  # one elite in one seed
    unchecked = f3.check(_rechecked_runs(0, rechecked=False))
    assert not unchecked.holds
    assert set(
        unchecked.ours["validity re-checked in highway-env (every seed)"].values()
    ) == {"not re-checked"}


def test_recheck_figures_read_only_sampled_rechecks():
    runs = _rechecked_runs(2)
    assert paper.recheck_figures(runs, "highway-upper") == {
        "elites": 6120,
        "disagreements": 2,
        "bound": pytest.approx(0.0017),
    }
    assert paper.recheck_figures(runs, "planning-multimodal-paper") is None


def test_the_paper_budget_runs_the_shipped_highway_recheck():
    from lfbd.paper._tables import TABLE_CELLS

    highway = [
        c for c in (*paper.CELLS, *TABLE_CELLS) if c.experiment.startswith("highway")
    ]
    assert len(highway) == 12
    for cell in highway:
        assert "constraints" not in cell.settings  # the shipped config's own
        assert cell.quick_settings["constraints"] == []  # quick: no re-check


def test_every_finding_names_its_source_and_cells():
    ids = [f.id for f in FINDINGS]
    assert ids == [f"F{i}" for i in range(1, 10)]
    known = {c.label for c in paper.CELLS}
    for finding in FINDINGS:
        assert finding.source and finding.claim.endswith(".")
        assert set(finding.cells_for(quick=False)) <= known


def test_the_four_mode_demos_are_the_tutorials(tmp_path):
    script = ROOT / "docs" / "tutorials" / "four_modes" / "make_demos.py"
    spec = importlib.util.spec_from_file_location("make_demos", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(str(tmp_path / "demos.npz"))
    with np.load(tmp_path / "demos.npz", allow_pickle=False) as tutorial:
        ours = four_mode_demos()
        assert len(tutorial.files) == len(ours) == 12
        expected = np.stack([tutorial[name] for name in tutorial.files])
        np.testing.assert_allclose(np.stack(list(ours.values())), expected)


def test_an_unknown_finding_is_refused_in_one_sentence(tmp_path, capsys):
    code = cli.main(["reproduce", "--only", "F1", "F99", "--out", str(tmp_path)])
    assert code == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "unknown finding 'F99'" in err and "F1, F2" in err
    assert not (tmp_path / "findings.json").exists()


@pytest.mark.slow
@pytest.mark.timeout(600)  # 37 runs, two at a time: about 2.5 min on 2 cores
def test_quick_reproduce_holds_every_checked_finding(tmp_path, capsys):
    out = tmp_path / "quick"
    argv = ["reproduce", "--quick", "--parallel", "2", "--out", str(out)]
    assert cli.main(argv) == 0, capsys.readouterr().err[-3000:]
    findings = json.loads((out / "findings.json").read_text())
    assert [f["id"] for f in findings] == [f"F{i}" for i in range(1, 10)]
    checked = [f for f in findings if f["checked"]]
    assert {f["id"] for f in checked} >= {"F1", "F2", "F3", "F4", "F5", "F8"}
    assert all(f["holds"] is True for f in checked)
    assert all(f["runs"] and f["paper"] and f["ours"] for f in checked)
    skipped = [f for f in findings if not f["checked"]]
    assert all(f["holds"] is None and f["why"] for f in skipped)
    report = (out / "report.md").read_text()
    assert "| F1 |" in report and "| F9 |" in report and "not checked" in report
    # The tables: the quick runs' numbers where a quick finding ran the cell.
    tables = json.loads((out / "tables.json").read_text())
    assert [t["id"] for t in tables] == ["table-2", "table-3", "gmm-components"]
    assert all(t["budget"] == "quick" for t in tables)
    assert tables[0]["rows"][0]["ours"]["hashed"]["seeds"] == 3
    assert "## The paper's tables beside ours" in report


def test_every_table_row_reads_known_cells():
    from lfbd.paper._tables import TABLE_CELLS, TABLES

    known = {c.label for c in (*paper.CELLS, *TABLE_CELLS)}
    assert len(known) == len(paper.CELLS) + len(TABLE_CELLS)  # no label twice
    for table in TABLES:
        for row in table.rows:
            assert set(row.cells) == {"paper", "hashed"}
            assert set(row.cells.values()) <= known, row.label


def test_the_tables_are_the_runs_numbers_beside_the_papers():
    from lfbd.paper._tables import table_records, tables_markdown

    rows = [
        {
            "cell": "planning-multimodal",
            "seed": s,
            "status": "done",
            "total_solutions": t,
            "valid_solutions": v,
        }
        for s, (t, v) in enumerate([(100, 40), (110, 44), (120, 48)])
    ]
    rows.append(
        {
            "cell": "franka",
            "seed": 0,
            "status": "done",
            "total_solutions": 50,
            "valid_solutions": 5,
        }
    )
    rows.append({"cell": "planning-upper", "seed": 0, "status": "failed"})
    rows.append(
        {
            "cell": "highway-upper",
            "seed": 0,
            "status": "done",
            "total_solutions": 300,
            "valid_solutions": 30,
            "constraints.highway.elites": 2030,
            "constraints.highway.disagreements": 0,
            "constraints.highway.disagreement_bound_95": 0.0015,
        }
    )
    records = table_records(RunSet(pd.DataFrame(rows), {}))
    table_2 = {r["label"]: r for r in records[0]["rows"]}
    multimodal = table_2["planning multimodal, top-6 of 20"]
    assert multimodal["paper"] == ["7703 ± 20", "6584 ± 38"]  # the paper's Table 2
    assert multimodal["ours"]["hashed"] == {
        "total": "110 ± 8",
        "valid": "44 ± 3",
        "valid_share": 0.4,
        "seeds": 3,
        "recheck": None,  # trained on the real simulator: nothing to re-check
    }
    assert multimodal["ours"]["paper"] is None  # its cell was not run
    assert table_2["planning upper, top-6 of 10"]["ours"]["hashed"] is None  # failed
    table_3 = {r["label"]: r for r in records[1]["rows"]}
    assert (
        table_3["franka multimodal, top-6 of 25 + likelihood"]["ours"]["hashed"][
            "total"
        ]
        == "50"
    )
    text = tables_markdown(records)
    assert (
        "| planning multimodal, top-6 of 20 | 7703 ± 20 | 6584 ± 38 | — | — "
        "| 110 ± 8 | 44 ± 3 |" in text
    )
    assert "### Table 3: total and valid solutions" in text
    # Table 2 holds the re-checked highway run, Table 3 none
    table_2_text, table_3_text = text.split("### Table 3")
    assert (
        "re-checked in the real simulator where a run trained on a twin: 0 "
        "disagreements in 2,030 elites re-simulated"
    ) in table_2_text
    assert "re-checked" not in table_3_text.split("### App.")[0]


@pytest.mark.parametrize(
    ("unique", "smaller_share", "holds"),
    [((150, 900), 0.02, True), ((150, 900), 0.4, False), ((900, 150), 0.02, False)],
)
def test_the_vae_finding_reads_the_papers_own_measures(
    monkeypatch, tmp_path, unique, smaller_share, holds
):
    baselines = pytest.importorskip("lfbd_vae.baselines")
    (f6,) = [f for f in FINDINGS if f.id == "F6"]
    valid = {
        "all": {"valid": False},
        "mode above": {"valid": True},
        "mode below": {"valid": True},
    }
    monkeypatch.setattr(baselines, "gmr_baseline", lambda run: (valid, {}))

    def described(unique_encodings, share):
        return {
            "n": 1000,
            "unique_encodings": unique_encodings,
            "active_dims": 2,
            "distinct_codes": 10,
            "mode_share": {"above": 1 - share, "below": share},
        }

    figures = {
        "demonstrations": described(unique[0], smaller_share),
        "archive": described(unique[1], 0.3),
    }
    monkeypatch.setattr(
        baselines, "vae_generator", lambda run, trajectories, samples: (figures, {})
    )

    class Run:
        def valid_trajectories(self):
            return None

    monkeypatch.setattr(RunSet, "run", lambda self, label, seed=0: Run())
    outcome = f6.check(_runs({}))
    assert outcome.holds is holds
    assert (
        outcome.ours["unique encodings of 1000 samples, demo-trained / archive-trained"]
        == f"{unique[0]} / {unique[1]}"
    )
    if holds:
        assert outcome.note.startswith("All three parts reproduce.")
    else:
        assert outcome.note.startswith("Does not reproduce: ")
    if smaller_share >= paper.MODE_COLLAPSE_SHARE:
        assert "samples certain modes only (Fig. 7 A)" in outcome.note


def test_the_findings_page_says_how_many_hold():
    from lfbd.paper import findings_markdown

    record = {"source": "Sec. 5", "claim": "c", "budget": "paper", "checked": True}
    records = [
        {**record, "id": "F1", "holds": True, "paper": 1, "ours": 1},
        {**record, "id": "F6", "holds": False, "paper": 1, "ours": 2},
        {**record, "id": "F7", "holds": None, "checked": False, "why": "needs x"},
    ]
    text = findings_markdown(records)
    assert text.startswith("Budgets: the paper's. 1 of the 2 checked findings hold; F6")
    assert "| F7 | Sec. 5 | c | not checked (needs x) |" in text
    alone = findings_markdown(records[1:])  # lfbd reproduce --only F6
    assert alone.startswith("Budgets: the paper's. It does not hold.")
