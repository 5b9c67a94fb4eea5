"""Callbacks: code that watches a run, iteration by iteration.

A callback ([`Callback`][lfbd.callbacks.Callback]) gets ``on_run_start``,
``on_iteration`` (with the iteration's metrics record) and ``on_run_end``; it may ask
the loop to stop. They are plugins of the entry-point group ``lfbd.callbacks``, listed
in a config as ``callbacks: [{name: tensorboard, log_dir: tb}]``. Built-ins:
``progress`` (tqdm), ``metrics-csv`` (``metrics.csv``), ``checkpoint`` (also made from
the config's ``checkpoint:`` section) and ``tensorboard`` (``pip install
'lfbd[tensorboard]'``).

- [`Callback`][lfbd.callbacks.Callback]: Hooks called by the run loop; override the ones
  you need.
- [`RunContext`][lfbd.callbacks.RunContext]: What a callback sees of a run.
- [`ProgressBar`][lfbd.callbacks.ProgressBar]: A tqdm bar over the evaluation budget,
  with archive size and valid elites.
- [`MetricsCSV`][lfbd.callbacks.MetricsCSV]: Writes ``metrics.csv`` (one row per
  iteration) into the run folder when the search ends, and every ``every_iterations``
  iterations if set.
- [`Checkpointer`][lfbd.callbacks.Checkpointer]: Writes resumable checkpoints
  (`checkpoints`) after every ``every_iterations`` iterations and/or every
  ``every_seconds``, and one when the search is stopped early; keeps the newest
  ``keep``.
- [`TensorBoardLogger`][lfbd.callbacks.TensorBoardLogger]: Logs each iteration's archive
  size, valid elites, QD score, coverage and best reward (x axis: evaluations), and at
  the end the trajectory figure as an image.
- [`WandbLogger`][lfbd.callbacks.WandbLogger] (``wandb``, ``pip install
  'lfbd[wandb]'``) and [`MLflowLogger`][lfbd.callbacks.MLflowLogger] (``mlflow``,
  ``pip install 'lfbd[mlflow]'``): the same, and the resolved config as parameters;
  offline, into the run folder, unless ``WANDB_MODE`` / ``MLFLOW_TRACKING_URI`` say
  otherwise.
"""

from lfbd.callbacks._base import Callback, RunContext
from lfbd.callbacks._builtin import (
    Checkpointer,
    InterruptHandler,
    MetricsCSV,
    ProgressBar,
)
from lfbd.callbacks._tensorboard import TensorBoardLogger
from lfbd.callbacks._trackers import MLflowLogger, WandbLogger

__all__ = [
    "Callback",
    "Checkpointer",
    "InterruptHandler",
    "MLflowLogger",
    "MetricsCSV",
    "ProgressBar",
    "RunContext",
    "TensorBoardLogger",
    "WandbLogger",
]
