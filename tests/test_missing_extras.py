"""Each optional extra, missing, is one sentence with its install command: the
report (plotly), the trackers, Minari and MuJoCo. A module set to ``None`` in
``sys.modules`` is one Python cannot import or find."""

from __future__ import annotations

import sys

import pytest

from lfbd.callbacks._tensorboard import TensorBoardLogger
from lfbd.callbacks._trackers import MLflowLogger, WandbLogger
from lfbd.cli._main import EXIT_BAD_INPUT, main
from lfbd.errors import MissingExtraError
from lfbd.registry import _plugins as plugins


def _one_sentence(capsys, argv, install):
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.rstrip().endswith(f"pip install 'lfbd[{install}]'.")
    return err


def test_the_report_without_plotly(finished_run, capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "plotly", None)
    monkeypatch.setitem(sys.modules, "plotly.offline", None)
    argv = ["report", str(finished_run), "--out", str(tmp_path / "r.html")]
    err = _one_sentence(capsys, argv, "report")
    assert "lfbd report needs plotly, which is not installed" in err
    assert not (tmp_path / "r.html").exists()


def test_minari_export_without_minari(finished_run, capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "minari", None)
    argv = ["export", str(finished_run), "--format", "minari", "--out", str(tmp_path)]
    assert "needs minari" in _one_sentence(capsys, argv, "minari")


@pytest.mark.parametrize(
    ("tracker", "module", "extra"),
    [
        (WandbLogger, "wandb", "wandb"),
        (MLflowLogger, "mlflow", "mlflow"),
        (TensorBoardLogger, "tensorboardX", "tensorboard"),
    ],
)
def test_a_tracker_without_its_package_refuses_before_the_run(
    tracker, module, extra, monkeypatch
):
    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(MissingExtraError) as refused:
        tracker()
    assert str(refused.value) == (
        f"{tracker.__name__} needs {module}, which is not installed: "
        f"pip install 'lfbd[{extra}]'."
    )


def test_a_tracker_named_in_a_run_without_its_package(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "wandb", None)
    argv = ["run", "planning-lower", "--set", "evaluations=600"]
    argv += ["--set", "initial_samples=300", "--set", "callbacks=[{name: wandb}]"]
    err = _one_sentence(capsys, [*argv, "--out", str(tmp_path / "r")], "wandb")
    assert "WandbLogger needs wandb" in err
    assert not (tmp_path / "r" / "summary.json").exists()


def test_a_mujoco_task_without_mujoco(monkeypatch):
    pytest.importorskip("gymnasium")
    monkeypatch.setitem(sys.modules, "mujoco", None)
    # gymnasium's MuJoCo modules imported again, as on a machine without MuJoCo
    package = "gymnasium.envs.mujoco"
    for name in [m for m in sys.modules if m.split(".")[:3] == package.split(".")]:
        monkeypatch.delitem(sys.modules, name)
    environment = plugins.load("environments", "gymnasium")
    with pytest.raises(MissingExtraError) as refused:
        environment(id="Reacher-v5", max_steps=10)
    assert str(refused.value) == (
        "environment gymnasium: id = 'Reacher-v5' needs MuJoCo, which is not "
        "installed: pip install 'lfbd[mujoco]'."
    )
