"""The archive as a dataset (the paper's App. A.8): every elite's trajectory with its
code, reward, validity and likelihood, for offline learning or data augmentation.

``lfbd export RUN`` writes ``RUN/export/archive-dataset.npz`` (plain numpy, no pickle):

- ``states`` ``(total_states, state_dim)`` and ``offsets`` ``(n + 1,)``: the ``n``
  trajectories in [`TrajectoryBatch`][lfbd.trajectories.TrajectoryBatch] layout
  (trajectory ``i`` is ``states[offsets[i]:offsets[i + 1]]``), re-simulated from the
  elites with their rollout seeds;
- per trajectory: ``solution`` ``(n, param_dim)``, ``code`` ``(n, d_z)``,
  ``reward``, ``valid``, ``log_likelihood``, ``rollout_seed``, ``cell`` (the archive
  cell index);
- ``header``: JSON with the run's name, environment, encoder and what was kept.

This dataset is state-only, as the demonstrations are (the policies are parameter
vectors). ``lfbd export RUN --format minari``
([`lfbd.views`][lfbd.views]) writes a Minari dataset instead, with
per-step actions and rewards where the environment records them.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from lfbd.errors import LfbdError
from lfbd.trajectories import TrajectoryBatch
from lfbd.utils._atomic import atomic_path, make_folder
from lfbd.utils._npz import save_npz
from lfbd.utils._safe_read import UnsafeFileError, json_member, read_npz
from lfbd.views._run_like import RunLike, resimulate

FORMAT = "lfbd-archive-dataset 1"

#: The arrays of a dataset with one row per trajectory.
_PER_TRAJECTORY = ("solution", "code", "reward", "valid", "log_likelihood", "cell")


class DatasetFileError(LfbdError, ValueError):
    """A file is not a readable lfbd archive dataset; the message names it and what
    is wrong."""


def archive_digest(run: RunLike) -> str:
    """A SHA-256 of the run's archive contents (cells, solutions, objectives,
    measures): a dataset whose header holds another digest was exported from
    another archive."""
    data = run.archive.data()
    order = np.argsort(data["index"], kind="stable")
    digest = hashlib.sha256()
    for name in ("index", "solution", "objective", "measures"):
        digest.update(np.ascontiguousarray(data[name][order]).tobytes())
    return digest.hexdigest()


def archive_dataset(run: RunLike, *, valid_only: bool = False) -> dict[str, np.ndarray]:
    """The arrays of the dataset (see the module docstring), elites in archive
    order; ``valid_only`` keeps the valid elites only."""
    data = run.archive.data()
    keep = data["valid"].astype(bool) if valid_only else np.ones(len(run.archive), bool)
    seeds = data.get("rollout_seed")
    rollouts = resimulate(
        run.environment,
        data["solution"][keep],
        None if seeds is None else seeds[keep],
    )
    arrays = {
        "states": rollouts.states.states,
        "offsets": rollouts.states.offsets,
        "solution": data["solution"][keep],
        "code": data["measures"][keep],
        "reward": data["objective"][keep],
        "valid": data["valid"][keep].astype(bool),
        "log_likelihood": data["log_likelihood"][keep],
        "cell": data["index"][keep],
    }
    if seeds is not None:
        arrays["rollout_seed"] = seeds[keep]
    return arrays


def write_dataset(run: RunLike, path: str | Path, *, valid_only: bool = False) -> Path:
    """Writes the dataset of ``run`` to ``path`` (``.npz``) atomically."""
    path = Path(path)
    arrays: dict[str, Any] = dict(archive_dataset(run, valid_only=valid_only))
    header = {
        "format": FORMAT,
        "run": run.config.name,
        "environment": run.config.environment.name,
        "encoder": run.config.encoder.name,
        "valid_only": valid_only,
        "trajectories": int(len(arrays["offsets"]) - 1),
        "archive_digest": archive_digest(run),
    }
    make_folder(path.parent)
    with atomic_path(path) as temporary, open(temporary, "wb") as handle:
        arrays["header"] = np.array(json.dumps(header))
        save_npz(handle, arrays)
    return path


def load_dataset(path: str | Path) -> tuple[TrajectoryBatch, dict[str, Any]]:
    """Reads a dataset written by [`write_dataset()`][lfbd.views.write_dataset]
    (``allow_pickle=False``), checking its layout before anything uses it.

    Returns:
        ``(trajectories, fields)``: the trajectories as a batch, and every other
        array plus ``header`` (a dict).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        DatasetFileError: ``path`` is not a readable lfbd archive dataset; the
            message names it and what is wrong.
    """
    try:
        arrays = read_npz(path)
    except UnsafeFileError as error:
        raise DatasetFileError(str(error)) from None
    header = _dataset_header(path, arrays)
    arrays.pop("header")
    trajectories = _dataset_trajectories(path, arrays)
    for name in _PER_TRAJECTORY:
        if name in arrays and len(np.atleast_1d(arrays[name])) != len(trajectories):
            raise DatasetFileError(
                f"{str(path)!r}: {name!r} has {len(np.atleast_1d(arrays[name]))} "
                f"rows for {len(trajectories)} trajectories."
            )
    return trajectories, {"header": header, **arrays}


def dataset_is_current(path: str | Path, run: RunLike, *, valid_only: bool) -> bool:
    """Whether ``path`` is a readable dataset exported from ``run``'s archive as it
    is now (same digest, same ``valid_only``): a stale or damaged file is not."""
    try:
        _, fields = load_dataset(path)
    except (FileNotFoundError, DatasetFileError):
        return False
    header = fields["header"]
    return (
        header.get("archive_digest") == archive_digest(run)
        and header.get("valid_only") is valid_only
    )


def _dataset_header(path: str | Path, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    try:
        header = json_member(arrays, "header", path)
    except UnsafeFileError as error:
        raise DatasetFileError(str(error)) from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise DatasetFileError(f"{str(path)!r} is not an lfbd archive dataset.")
    return header


def _dataset_trajectories(
    path: str | Path, arrays: dict[str, np.ndarray]
) -> TrajectoryBatch:
    """``states`` and ``offsets`` popped from ``arrays``, checked as a batch."""
    where = str(path)
    missing = [key for key in ("states", "offsets") if key not in arrays]
    if missing:
        raise DatasetFileError(f"{where!r} has no {missing[0]!r} array.")
    states, offsets = arrays.pop("states"), arrays.pop("offsets")
    if states.ndim != 2 or states.dtype.kind != "f":
        raise DatasetFileError(
            f"{where!r}: 'states' must be a 2-D float array, not {states.dtype} of "
            f"shape {states.shape}."
        )
    if offsets.ndim != 1 or offsets.dtype.kind not in "iu" or len(offsets) < 1:
        raise DatasetFileError(
            f"{where!r}: 'offsets' must be a 1-D integer array, not {offsets.dtype} "
            f"of shape {offsets.shape}."
        )
    if offsets[0] != 0 or offsets[-1] != len(states) or np.any(np.diff(offsets) < 0):
        raise DatasetFileError(
            f"{where!r}: 'offsets' must rise from 0 to the {len(states)} states "
            "without decreasing."
        )
    return TrajectoryBatch(states, offsets.astype(np.int64))
