"""Experiment trackers beside TensorBoard: Weights & Biases and MLflow.

Both log what [`TensorBoardLogger`][lfbd.callbacks.TensorBoardLogger] logs (the
scalars of `tracked_scalars()` against evaluations, and at the end the trajectory
figure), plus the run's resolved config as the tracker's parameters.

Both write into the run folder by default: W&B offline (``RUN/wandb``, upload later
with ``wandb sync``), MLflow to a SQLite store (``RUN/mlflow/mlflow.db``, its
artifacts beside it; ``mlflow ui --backend-store-uri sqlite:///RUN/mlflow/mlflow.db``
shows it). A config is shared, so it can only name folders inside the run folder;
sending to a server is the user's own choice, made where the libraries expect it:
``WANDB_MODE=online`` and ``MLFLOW_TRACKING_URI`` in the environment.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from lfbd.callbacks._base import Callback, RunContext
from lfbd.errors import MissingExtraError
from lfbd.store._layout import RunLayout
from lfbd.utils._atomic import make_folder, refuse_links


def tracked_scalars(run: RunContext, record: dict[str, Any]) -> dict[str, float]:
    """The scalars every tracker logs after an iteration (x axis: ``evaluations``)."""
    scalars = {
        f"archive/{key}": float(record[key])
        for key in ("archive_size", "valid_elites", "qd_score", "best_reward")
    }
    scalars["archive/coverage"] = float(run.state.archive.stats.coverage)
    return scalars


def check_relative_folder(owner: str, folder: str | None) -> None:
    """Refuses a tracker folder that a shared config could aim outside the run
    folder: an absolute path, ``..``, or a character that a URL decoder (SQLAlchemy's
    ``sqlite:///`` URL, a file URI) would turn into another path (``%``, ``?``,
    ``#``, a backslash) or a control character.

    Raises:
        ValueError: ``owner`` names the setting in the message.
    """
    if folder is None:
        return
    parts = Path(folder).parts
    odd = set(folder) & set("%?#\\") or any(ord(c) < 32 for c in folder)
    if Path(folder).is_absolute() or ".." in parts or not parts or odd:
        raise ValueError(
            f"{owner} = {folder!r}: give a relative path inside the run folder (no "
            "leading '/', no '..', none of % ? # \\)."
        )


def tracker_folder(run: RunContext, folder: str | None, default: Path) -> Path:
    """``folder`` inside the run folder (the current folder for a run kept in
    memory), or ``default``; made if missing.

    Raises:
        lfbd.utils._atomic.SymlinkedFolderError: The folder, or one on the way to it
            from the run folder, is a symbolic link (a `ValueError`).
        ValueError: It resolves outside the run folder.
    """
    base = run.path or Path()
    chosen = default if folder is None else base / folder
    refuse_links(chosen, base)
    if not chosen.resolve().is_relative_to(base.resolve()):
        raise ValueError(
            f"{str(chosen)!r} leads outside the run folder: a tracker writes only "
            "inside it."
        )
    return make_folder(chosen)


def _flat_config(run: RunContext) -> dict[str, Any]:
    """The resolved config as ``{"encoder.m": 6, ...}`` (plain JSON values)."""
    config = run.components.config.model_dump(mode="json")
    flat: dict[str, Any] = {}

    def walk(value: Any, prefix: str) -> None:
        if isinstance(value, dict) and value:
            for key, inner in value.items():
                walk(inner, f"{prefix}.{key}" if prefix else str(key))
        else:
            flat[prefix] = value

    walk(config, "")
    return flat


def _final_figure(run: RunContext, wanted: bool) -> Any:
    """The trajectory figure at the end of a whole run, or None."""
    if not wanted or run.interrupted or not len(run.state.archive):
        return None
    from lfbd.views._plots import trajectory_figure

    return trajectory_figure(run.as_run())


def _close(figure: Any) -> None:
    import matplotlib.pyplot as plt

    plt.close(figure)


class WandbLogger(Callback):
    """Logs a run to Weights & Biases (``pip install 'lfbd[wandb]'``).

    Args:
        project: The W&B project.
        dir: Where W&B writes, a relative path inside the run folder; default the
            run folder itself (W&B makes ``wandb/`` in it).
        mode: ``"offline"`` (the default, unless ``WANDB_MODE`` says otherwise) or
            ``"disabled"``. Online logging is the user's choice: ``WANDB_MODE=online``.
        figure: Log the final trajectory figure (re-simulates the valid elites).

    Raises:
        MissingExtraError: wandb is not installed.
        ValueError: ``dir`` leaves the run folder, or ``mode`` is not one of the
            two.
    """

    def __init__(
        self,
        *,
        project: str = "lfbd",
        dir: str | None = None,
        mode: str = "offline",
        figure: bool = True,
    ) -> None:
        if mode not in ("offline", "disabled"):
            raise ValueError(
                f"WandbLogger.mode = {mode!r}: 'offline' or 'disabled' (to log online, "
                "set WANDB_MODE=online in your environment)."
            )
        MissingExtraError.unless_installed("wandb", "WandbLogger", "wandb")
        check_relative_folder("WandbLogger.dir", dir)
        self.project, self.dir, self.mode, self.figure = project, dir, mode, figure
        self._run: Any = None

    def on_run_start(self, run: RunContext) -> None:
        import wandb

        default = run.path if run.path is not None else Path("runs")
        folder = tracker_folder(run, self.dir, default)
        self._run = wandb.init(
            project=self.project,
            name=run.components.config.name,
            dir=str(folder),
            mode=os.environ.get("WANDB_MODE", self.mode),  # type: ignore[arg-type]
            config=_flat_config(run),
            settings=wandb.Settings(silent=True),
            reinit="create_new",
        )

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        step = int(record["evaluations"])
        self._run.log({**tracked_scalars(run, record), "evaluations": step}, step=step)

    def on_run_end(self, run: RunContext) -> None:
        if self._run is None:
            return
        figure = _final_figure(run, self.figure)
        if figure is not None:
            import wandb

            self._run.log(
                {"trajectories": wandb.Image(figure)}, step=run.state.evaluations
            )
            _close(figure)
        self._run.finish()
        self._run = None


class MLflowLogger(Callback):
    """Logs a run to MLflow (``pip install 'lfbd[mlflow]'``).

    Args:
        experiment: The MLflow experiment.
        dir: Where the SQLite store and the artifacts go, a relative path inside
            the run folder; default ``RUN/mlflow``. ``MLFLOW_TRACKING_URI`` in the
            environment (a server, say) takes its place.
        figure: Log the final trajectory figure as ``trajectories.png``.

    Raises:
        MissingExtraError: mlflow is not installed.
        ValueError: ``dir`` leaves the run folder.
    """

    def __init__(
        self, *, experiment: str = "lfbd", dir: str | None = None, figure: bool = True
    ) -> None:
        MissingExtraError.unless_installed("mlflow", "MLflowLogger", "mlflow")
        check_relative_folder("MLflowLogger.dir", dir)
        self.experiment, self.dir, self.figure = experiment, dir, figure
        self._client: Any = None
        self._run_id: str | None = None

    def on_run_start(self, run: RunContext) -> None:
        from mlflow import MlflowClient

        uri = os.environ.get("MLFLOW_TRACKING_URI")
        artifacts = None
        if not uri:
            default = RunLayout(run.path or Path("runs")).mlflow
            folder = tracker_folder(run, self.dir, default).resolve()
            uri = f"sqlite:///{folder / 'mlflow.db'}"
            artifacts = (folder / "artifacts").as_uri()
        self._client = MlflowClient(tracking_uri=uri)
        found = self._client.get_experiment_by_name(self.experiment)
        experiment_id = (
            found.experiment_id
            if found is not None
            else self._client.create_experiment(
                self.experiment, artifact_location=artifacts
            )
        )
        name = run.components.config.name
        self._run_id = self._client.create_run(experiment_id, run_name=name).info.run_id
        from mlflow.entities import Param

        params = [Param(k, str(v)[:6000]) for k, v in _flat_config(run).items()]
        for start in range(0, len(params), 100):  # log_batch takes 100 at a time
            self._client.log_batch(self._run_id, params=params[start : start + 100])

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        from mlflow.entities import Metric

        step, now = int(record["evaluations"]), int(time.time() * 1000)
        metrics = [
            Metric(key, value, now, step)
            for key, value in tracked_scalars(run, record).items()
        ]
        self._client.log_batch(self._run_id, metrics=metrics)  # one call, not five

    def on_run_end(self, run: RunContext) -> None:
        if self._run_id is None:
            return
        figure = _final_figure(run, self.figure)
        if figure is not None:
            name = RunLayout.TRAJECTORIES_PLOT  # the name it has in the run folder
            self._client.log_figure(self._run_id, figure, name)
            _close(figure)
        status = "KILLED" if run.interrupted else "FINISHED"
        self._client.set_terminated(self._run_id, status=status)
        self._run_id = None
