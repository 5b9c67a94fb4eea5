"""``lfbd baselines``: the VAE, GMR and GAN baselines on a small planning run."""

from __future__ import annotations

import json

import pytest

import lfbd
from lfbd.cli._main import main

pytestmark = pytest.mark.slow  # trains three networks

QUICK = ["--vae-iterations", "200", "--gan-iterations", "200", "--gan-every", "100"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("baselines") / "run"
    lfbd.run(
        "planning-multimodal",
        overrides={"evaluations": 4000, "initial_samples": 2000, "plots": False},
        out=folder,
        progress=False,
    )
    return folder


@pytest.fixture(scope="module")
def figures(run_dir):
    assert main(["baselines", str(run_dir), *QUICK, "--samples", "200"]) == 0
    return json.loads((run_dir / "baselines" / "baselines.json").read_text())


def test_writes_its_table_figures_and_data(run_dir, figures):
    out = run_dir / "baselines"
    for name in ("table.md", "vae-samples.npz", "gmr.npz", "gan-modes.csv"):
        assert (out / name).is_file(), name
    for name in ("vae.png", "gmr.png", "gan.png"):
        assert (out / name).stat().st_size > 10_000, name
    # The archive-trained VAE read the export, the path users get.
    assert (run_dir / "export" / "archive-dataset-valid.npz").is_file()
    table = (out / "table.md").read_text()
    assert "VAE on the archive" in table and "GMR" in table and "GAN" in table


def test_gmr_is_mean_seeking_on_multimodal_demonstrations(figures):
    gmr = figures["gmr"]
    assert gmr["all"]["valid"] is False  # the mean of both sides hits the obstacle
    assert gmr["mode above"]["valid"] and gmr["mode below"]["valid"]
    assert gmr["mode above"]["mode"] == "above"


def test_vae_and_gan_samples_are_described(figures, run_dir):
    vae = figures["vae"]
    assert vae["demonstrations"]["trained_on"] == 28
    valid = lfbd.load_run(run_dir).archive.data("valid").sum()
    assert vae["archive"]["trained_on"] == valid
    for row in (vae["demonstrations"], vae["archive"], figures["gan"]["final"]):
        assert row["n"] == 200 and 0 <= row["valid_share"] <= 1
        assert sum(row["mode_share"].values()) == pytest.approx(1.0)
        assert 1 <= row["distinct_codes"] <= 200
    assert [row["step"] for row in figures["gan_history"]] == [100, 200]


def test_bad_input_gets_one_sentence_and_exit_2(tmp_path, capsys):
    assert main(["baselines", str(tmp_path)]) == 2
    assert "not an lfbd run folder" in capsys.readouterr().err
    assert main(["baselines", str(tmp_path), "--samples", "0"]) == 2
    assert "--samples must be at least 1" in capsys.readouterr().err
