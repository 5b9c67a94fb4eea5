"""The W&B and MLflow callbacks against the real libraries, offline and into the run
folder: the same scalars as metrics.csv, the config, the final figure."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

import lfbd

SMALL = ["evaluations=1500", "initial_samples=500", "batch_size=500"]


def _wandb_records(path):
    """The protobuf records of a W&B ``.wandb`` file: a 7-byte header, then a
    LevelDB-style log of 32 KiB blocks (checksum, length, type, data)."""
    from wandb.proto import wandb_internal_pb2

    raw = path.read_bytes()
    position, pending = 7, b""
    while position + 7 <= len(raw):
        left = 32768 - position % 32768
        if left < 7:  # a block's tail too short for a header is padding
            position += left
            continue
        _, length, kind = struct.unpack("<IHB", raw[position : position + 7])
        if length == 0 and kind == 0:
            break
        data = raw[position + 7 : position + 7 + length]
        position += 7 + length
        pending = data if kind in (1, 2) else pending + data
        if kind in (1, 4):  # a whole record, or the last piece of one
            record = wandb_internal_pb2.Record()
            record.ParseFromString(pending)
            yield record


@pytest.fixture(autouse=True)
def _offline(monkeypatch):
    for variable in ("WANDB_MODE", "MLFLOW_TRACKING_URI", "WANDB_API_KEY"):
        monkeypatch.delenv(variable, raising=False)


def test_wandb_logs_the_metrics_config_and_figure_offline(tmp_path):
    pytest.importorskip("wandb")
    run = lfbd.run(
        "planning-lower",
        overrides=[*SMALL, "callbacks=[{name: wandb}]"],
        out=tmp_path / "r",
        progress=False,
    )
    (log,) = (tmp_path / "r" / "wandb").glob("offline-run-*/run-*.wandb")
    history, config = [], {}
    for record in _wandb_records(log):
        kind = record.WhichOneof("record_type")
        if kind == "history":
            history.append(
                {
                    i.key or "/".join(i.nested_key): i.value_json
                    for i in record.history.item
                }
            )
        elif kind == "run":
            config |= {
                i.key: json.loads(i.value_json) for i in record.run.config.update
            }
    scalars = [row for row in history if "archive/qd_score" in row]
    np.testing.assert_allclose(
        [float(row["archive/qd_score"]) for row in scalars], run.metrics["qd_score"]
    )
    assert [int(row["evaluations"]) for row in scalars] == list(
        run.metrics["evaluations"]
    )
    # the image: its keys nested under "trajectories" (type, path, sha256, ...)
    assert any("trajectories/path" in row for row in history)
    assert list(
        (tmp_path / "r" / "wandb").glob("offline-run-*/files/media/images/*.png")
    )
    assert config["encoder.name"] == "gmm-topm"


def test_mlflow_logs_the_metrics_config_and_figure_locally(tmp_path):
    mlflow = pytest.importorskip("mlflow")
    run = lfbd.run(
        "planning-lower",
        overrides=[*SMALL, "callbacks=[{name: mlflow, experiment: tests}]"],
        out=tmp_path / "r",
        progress=False,
    )
    store = tmp_path / "r" / "mlflow" / "mlflow.db"
    client = mlflow.MlflowClient(tracking_uri=f"sqlite:///{store}")
    (found,) = client.search_runs(
        [client.get_experiment_by_name("tests").experiment_id]
    )
    history = client.get_metric_history(found.info.run_id, "archive/qd_score")
    assert [m.step for m in history] == list(run.metrics["evaluations"])
    np.testing.assert_allclose([m.value for m in history], run.metrics["qd_score"])
    assert found.data.params["encoder.name"] == "gmm-topm"
    assert found.info.status == "FINISHED"
    artifacts = [a.path for a in client.list_artifacts(found.info.run_id)]
    assert artifacts == ["trajectories.png"]
    assert str(tmp_path / "r") in found.info.artifact_uri  # inside the run folder


@pytest.mark.parametrize("name", ["WandbLogger", "MLflowLogger"])
@pytest.mark.parametrize(
    "folder", ["/tmp/elsewhere", "../outside", "..%2Fvictim", "a%2F..%2F..", "x?y#z"]
)
def test_a_trackers_folder_stays_inside_the_run_folder(name, folder):
    from lfbd import callbacks

    with pytest.raises(ValueError, match=f"{name}.dir = .*inside the run folder"):
        getattr(callbacks, name)(dir=folder)


def test_a_shared_config_cannot_aim_mlflow_beside_the_run_folder(tmp_path):
    """``dir: "..%2Fvictim"`` passed the folder check as a literal name, and
    SQLAlchemy decoded ``%2F`` in the ``sqlite:///`` URL: victim/mlflow.db appeared
    beside the run folder."""
    config = lfbd.load_config("planning-lower").to_dict()
    config["callbacks"] = [{"name": "mlflow", "dir": "..%2Fvictim"}]
    with pytest.raises(ValueError, match=r"MLflowLogger\.dir"):
        lfbd.run(config, overrides=SMALL, out=tmp_path / "run", progress=False)
    assert not (tmp_path / "victim").exists()


def test_a_trackers_folder_is_never_reached_through_a_link(tmp_path):
    from lfbd.callbacks._trackers import tracker_folder

    class Context:
        path = tmp_path / "run"

    (tmp_path / "run").mkdir()
    (tmp_path / "victim").mkdir()
    (tmp_path / "run" / "mlflow").symlink_to(tmp_path / "victim")
    with pytest.raises(ValueError, match="symbolic link"):
        tracker_folder(Context(), None, tmp_path / "run" / "mlflow")
    with pytest.raises(ValueError, match="symbolic link"):
        tracker_folder(Context(), "mlflow/inner", tmp_path / "run" / "x")
    assert not any((tmp_path / "victim").iterdir())


def test_online_wandb_is_the_users_choice_not_the_configs():
    from lfbd.callbacks import WandbLogger

    with pytest.raises(ValueError, match="set WANDB_MODE=online in your environment"):
        WandbLogger(mode="online")
