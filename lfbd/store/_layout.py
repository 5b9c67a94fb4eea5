"""The layout of a run folder: the one place that names its files.

```text
runs/<name>/
  .lfbd-run          marker: this folder was made by lfbd (JSON: lfbd version)
  .lfbd.lock         held while a run writes the folder
  .lfbd.lock.owner   host and PID of the holder
  config.yaml        the fully resolved config
  demos.npz          the demonstrations the encoder was fitted on
  encoder.json       the fitted encoder: registry name, parameters, JSON state
  encoder.npz        ... and its arrays
  archive.npz        the archive
  metrics.csv        one row per iteration
  summary.json       the run's figures (written last: a folder with one holds a
                     whole search)
  analysis.json      the analysis
  trajectories.png   the plots
  archive_growth.png
  archive.png        lfbd plot --kind archive: the archive itself
  report.html        lfbd report: the run as one interactive, self-contained page
  search/            lfbd search's results, and the run's constraint checks
  export/            lfbd export's datasets (archive-dataset.npz, minari/)
  tensorboard/       the TensorBoard callback's event files (its default)
  mlflow/            the MLflow callback's SQLite store and artifacts (its default)
  wandb/             the W&B callback's offline run (W&B names it)
  checkpoints/       checkpoint-<iteration>.pkl, signed, while the run is unfinished
  encoder.pkl        a pickled encoder of lfbd before 0.1 (lfbd convert-run)
```

Every module that reads or writes a run file asks a
[`RunLayout`][lfbd.store.RunLayout] for its path; a test checks that no other module
spells a run file's name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True, init=False)
class RunLayout:
    """The paths of the run folder ``root``.

    Attributes:
        root: The run folder.
    """

    root: Path

    MARKER = ".lfbd-run"
    LOCK = ".lfbd.lock"
    LOCK_OWNER = ".lfbd.lock.owner"
    CONFIG = "config.yaml"
    DEMOS = "demos.npz"
    ENCODER_JSON = "encoder.json"
    ENCODER_NPZ = "encoder.npz"
    LEGACY_ENCODER = "encoder.pkl"
    ARCHIVE = "archive.npz"
    METRICS = "metrics.csv"
    SUMMARY = "summary.json"
    ANALYSIS = "analysis.json"
    TRAJECTORIES_PLOT = "trajectories.png"
    ARCHIVE_GROWTH_PLOT = "archive_growth.png"
    ARCHIVE_PLOT = "archive.png"
    REPORT = "report.html"
    SEARCH = "search"
    EXPORT = "export"
    TENSORBOARD = "tensorboard"
    MLFLOW = "mlflow"
    CHECKPOINTS = "checkpoints"
    #: A checkpoint's file name, from its iteration (``checkpoint_name``).
    CHECKPOINT_PATTERN = "checkpoint-{iteration:07d}.pkl"
    #: Matches every checkpoint's file name (``glob``).
    CHECKPOINT_GLOB = "checkpoint-*.pkl"
    #: A checkpoint's file name, its iteration captured (``re``).
    CHECKPOINT_REGEX = r"checkpoint-(\d+)\.pkl"
    #: ``lfbd export``'s default dataset file and Minari folder, in ``export/``.
    EXPORT_DATASET = "archive-dataset.npz"
    EXPORT_MINARI = "minari"
    #: The bookkeeping files that are not the run's contents.
    BOOKKEEPING = frozenset({MARKER, LOCK, LOCK_OWNER})

    def __init__(self, root: str | Path) -> None:
        object.__setattr__(self, "root", Path(root))

    @property
    def marker(self) -> Path:
        return self.root / self.MARKER

    @property
    def lock(self) -> Path:
        return self.root / self.LOCK

    @property
    def lock_owner(self) -> Path:
        return self.root / self.LOCK_OWNER

    @property
    def config(self) -> Path:
        return self.root / self.CONFIG

    @property
    def demos(self) -> Path:
        return self.root / self.DEMOS

    @property
    def encoder_json(self) -> Path:
        return self.root / self.ENCODER_JSON

    @property
    def encoder_npz(self) -> Path:
        return self.root / self.ENCODER_NPZ

    @property
    def legacy_encoder(self) -> Path:
        return self.root / self.LEGACY_ENCODER

    @property
    def archive(self) -> Path:
        return self.root / self.ARCHIVE

    @property
    def metrics(self) -> Path:
        return self.root / self.METRICS

    @property
    def summary(self) -> Path:
        return self.root / self.SUMMARY

    @property
    def analysis(self) -> Path:
        return self.root / self.ANALYSIS

    @property
    def trajectories_plot(self) -> Path:
        return self.root / self.TRAJECTORIES_PLOT

    @property
    def archive_growth_plot(self) -> Path:
        return self.root / self.ARCHIVE_GROWTH_PLOT

    @property
    def archive_plot(self) -> Path:
        return self.root / self.ARCHIVE_PLOT

    @property
    def report(self) -> Path:
        return self.root / self.REPORT

    @property
    def search(self) -> Path:
        return self.root / self.SEARCH

    @property
    def export(self) -> Path:
        return self.root / self.EXPORT

    @property
    def export_dataset(self) -> Path:
        return self.export / self.EXPORT_DATASET

    @property
    def export_minari(self) -> Path:
        return self.export / self.EXPORT_MINARI

    @property
    def tensorboard(self) -> Path:
        return self.root / self.TENSORBOARD

    @property
    def mlflow(self) -> Path:
        return self.root / self.MLFLOW

    @property
    def checkpoints(self) -> Path:
        return self.root / self.CHECKPOINTS

    def checkpoint(self, iteration: int) -> Path:
        """The checkpoint written after ``iteration``."""
        return self.checkpoints / self.CHECKPOINT_PATTERN.format(iteration=iteration)
