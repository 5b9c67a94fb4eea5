"""A third-party encoder whose parameters differ from the built-in's takes the
built-in's place in every form a user would write: --set name, a whole-section --set,
~key, a file with base:, a sweep grid."""

import json

import pytest

from lfbd.cli._main import main
from lfbd.config._loading import load_config
from lfbd.registry import _plugins as plugins
from lfbd.sweeps._ablation import load_sweep, run_sweep

SMALL = [
    "--set",
    "evaluations=1500",
    "--set",
    "initial_samples=1000",
    "--set",
    "batch_size=500",
    "--no-progress",
]


@pytest.fixture(autouse=True, scope="module")
def kmeans_installed():
    if "kmeans-topm" not in plugins.available("encoders"):
        pytest.fail(
            "the example plugin is not installed: "
            "pip install -e docs/examples/lfbd-kmeans"
        )
    assert plugins.available("encoders")["kmeans-topm"].startswith("lfbd-kmeans")


def _encoder_of(run_dir):
    summary = json.loads((run_dir / "summary.json").read_text())
    config = load_config(str(run_dir / "config.yaml"))
    return config.encoder, summary


@pytest.mark.parametrize(
    "sets",
    [
        ["encoder.name=kmeans-topm", "encoder.n_clusters=12"],
        ["encoder.n_clusters=12", "encoder.name=kmeans-topm"],  # order does not matter
        ["encoder={name: kmeans-topm, n_clusters: 12}"],
        ["~encoder.n_components", "encoder.name=kmeans-topm", "encoder.n_clusters=12"],
    ],
    ids=["name", "name-last", "whole-section", "tilde"],
)
def test_cli_forms(sets, tmp_path, capsys):
    out = tmp_path / "run"
    args = [a for s in sets for a in ("--set", s)]
    code = main(["run", "planning-multimodal", *args, *SMALL, "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    encoder, summary = _encoder_of(out)
    assert encoder.name == "kmeans-topm"
    assert encoder.kwargs == {"n_clusters": 12}  # nothing of gmm-topm's inherited
    assert summary["completed"] and summary["code_dim"] == 6
    assert summary["total_solutions"] > 10


def test_tilde_drops_a_key_of_a_file_section(tmp_path):
    (tmp_path / "km.yaml").write_text(
        "base: planning-multimodal\n"
        "encoder: {name: kmeans-topm, n_clusters: 12, m: 4, n_init: 2}\n"
    )
    config = load_config(tmp_path / "km.yaml", ["~encoder.n_init", "encoder.m=3"])
    assert config.encoder.kwargs == {"n_clusters": 12, "m": 3}


def test_base_file(tmp_path, capsys):
    (tmp_path / "km.yaml").write_text(
        "base: planning-multimodal\nname: km\n"
        "encoder: {name: kmeans-topm, n_clusters: 12, m: 4}\n"
    )
    out = tmp_path / "run"
    assert main(["run", str(tmp_path / "km.yaml"), *SMALL, "--out", str(out)]) == 0
    encoder, summary = _encoder_of(out)
    assert encoder.kwargs == {"n_clusters": 12, "m": 4}
    assert summary["code_dim"] == 4


def test_sweep_grid_over_encoder_names(tmp_path):
    (tmp_path / "sweep.yaml").write_text(
        "name: swap\nbase: planning-multimodal\n"
        "grid: {encoder.name: [gmm-topm, kmeans-topm]}\n"
        "cells:\n  - {label: km-section, encoder: {name: kmeans-topm, n_clusters: 8}}\n"
        "seeds: [0]\n"
        "set: {evaluations: 1500, initial_samples: 1000, batch_size: 500}\n"
    )
    results = run_sweep(
        load_sweep(tmp_path / "sweep.yaml"), out=tmp_path / "out", log=lambda _: None
    )
    assert list(results["status"]) == ["done"] * 3, results["error"].tolist()
    folders = sorted((tmp_path / "out" / "runs").iterdir())
    encoders = {f.name: _encoder_of(f / "seed0")[0] for f in folders}
    assert encoders["name=gmm-topm"].kwargs == {"n_components": 20, "m": 6}
    assert encoders["name=kmeans-topm"].kwargs == {}
    assert encoders["km-section"].kwargs == {"n_clusters": 8}
