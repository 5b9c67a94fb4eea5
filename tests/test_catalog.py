"""lfbd.config._catalog: experiments and sweeps found through the lfbd.experiments entry
points and ./experiments, without importing any plugin."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import EntryPoint

import pytest

from lfbd.config import _catalog as catalog
from lfbd.config._tree import ConfigError, config_path


def test_the_core_ships_the_planning_experiments_and_plugins_theirs():
    experiments = catalog.experiments()
    assert experiments["planning-multimodal"].source.name == "lfbd"
    assert experiments["planning-multimodal"].path.parts[-3:] == (
        "experiments",
        "planning",
        "multimodal.yaml",
    )
    assert experiments["highway-multimodal"].source.distribution == "lfbd-highway"
    assert experiments["planning-lower-vae"].source.distribution == "lfbd-vae"
    assert experiments["franka-multimodal"].source.distribution == "lfbd-franka"
    sweeps = catalog.sweeps()
    assert sweeps["encodings"].source.name == "lfbd"
    assert sweeps["highway-encodings"].source.distribution == "lfbd-highway"
    assert not any(name.startswith("ablations-") for name in experiments)


@pytest.mark.slow
def test_listing_imports_no_plugin():
    # In a fresh process: this one's modules are shared with the other tests.
    script = (
        "import sys\n"
        "from lfbd.config import experiments\n"
        "assert 'highway-multimodal' in experiments()\n"
        "assert not [m for m in sys.modules if m.startswith('lfbd_highway')]\n"
    )
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120)


def test_your_own_experiments_come_first(tmp_path, monkeypatch):
    mine = tmp_path / "experiments" / "planning"
    mine.mkdir(parents=True)
    (mine / "multimodal.yaml").write_text("base: planning-upper\n")
    (mine / "mine.yaml").write_text("base: planning-upper\n")
    monkeypatch.chdir(tmp_path)
    experiments = catalog.experiments()
    assert experiments["planning-multimodal"].source.name == "./experiments"
    assert experiments["planning-mine"].path == mine / "mine.yaml"
    assert experiments["planning-upper"].source.name == "lfbd"


def test_an_entry_point_naming_no_folder_is_passed_over(monkeypatch):
    real = catalog._entry_points()
    broken = [
        EntryPoint("gone", "no_such_package_anywhere:experiments", "lfbd.experiments"),
        EntryPoint("nofolder", "lfbd:no-such-folder", "lfbd.experiments"),
    ]
    monkeypatch.setattr(catalog, "_entry_points", lambda: [*real, *broken])
    names = [source.name for source in catalog.sources()]
    assert "gone" not in names and "nofolder" not in names
    assert "lfbd" in names


def test_an_experiment_no_package_ships_is_named(monkeypatch, tmp_path):
    monkeypatch.setattr(catalog, "_entry_points", lambda: [])
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="'planning-multimodal' is neither") as error:
        config_path("planning-multimodal")
    assert isinstance(error.value.__cause__, catalog.ExperimentNotFoundError)
