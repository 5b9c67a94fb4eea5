"""Callbacks: code that watches a run, iteration by iteration.

A callback (:class:`Callback`) gets ``on_run_start``, ``on_iteration`` (with the
iteration's metrics record) and ``on_run_end``; it may ask the loop to stop. They are
plugins of the entry-point group ``lfbd.callbacks``, listed in a config as
``callbacks: [{name: tensorboard, log_dir: tb}]``. Built-ins: ``progress`` (tqdm),
``metrics-csv`` (``metrics.csv``), ``checkpoint`` (also made from the config's
``checkpoint:`` section) and ``tensorboard`` (``pip install 'lfbd[tensorboard]'``).

.. autosummary::

    Callback
    RunContext
    ProgressBar
    MetricsCSV
    Checkpointer
    TensorBoardLogger
"""

from lfbd.callbacks._base import Callback, RunContext
from lfbd.callbacks._builtin import (
    Checkpointer,
    InterruptHandler,
    MetricsCSV,
    ProgressBar,
)
from lfbd.callbacks._tensorboard import TensorBoardLogger

__all__ = [
    "Callback",
    "Checkpointer",
    "InterruptHandler",
    "MetricsCSV",
    "ProgressBar",
    "RunContext",
    "TensorBoardLogger",
]
