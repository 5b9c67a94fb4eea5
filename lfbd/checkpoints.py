"""Resumable checkpoints of a run, written atomically and checked on reading.

A checkpoint file ``RUN_DIR/checkpoints/checkpoint-<iteration>.pkl`` is one line with
the SHA-256 of the payload, then the payload: a pickle of the run loop's state (archive,
scheduler with its emitters, every RNG, the metrics so far). It is written to a
temporary file, fsynced and renamed, and the previous checkpoints are deleted only
once the new one is complete, so a kill at any moment leaves at least one intact
checkpoint. Reading verifies the checksum and falls back to the previous checkpoint
when the newest is corrupt or truncated.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = [
    "CheckpointError",
    "latest_checkpoint",
    "list_checkpoints",
    "write_checkpoint",
]

_PREFIX = "checkpoint-"


class CheckpointError(RuntimeError):
    """No usable checkpoint; the message says where and why."""


def list_checkpoints(folder: str | Path) -> list[Path]:
    """Checkpoint files of ``folder``, newest first."""
    folder = Path(folder)
    files = [p for p in folder.glob(f"{_PREFIX}*.pkl") if p.is_file()]
    return sorted(files, key=lambda p: int(p.stem[len(_PREFIX) :]), reverse=True)


def write_checkpoint(
    folder: str | Path, iteration: int, state: dict[str, Any], *, keep: int = 2
) -> Path:
    """Writes ``state`` as checkpoint ``iteration`` and keeps the newest ``keep``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    payload = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
    digest = hashlib.sha256(payload).hexdigest().encode()
    path = folder / f"{_PREFIX}{iteration:07d}.pkl"
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        handle.write(digest + b"\n")
        handle.write(payload)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    directory = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
    for old in list_checkpoints(folder)[keep:]:
        old.unlink(missing_ok=True)
    return path


def _read(path: Path) -> dict[str, Any]:
    raw = path.read_bytes()
    digest, sep, payload = raw.partition(b"\n")
    if not sep or len(digest) != 64:
        raise CheckpointError(f"{path} has no checksum header (truncated?)")
    if hashlib.sha256(payload).hexdigest().encode() != digest:
        raise CheckpointError(f"{path} is corrupt or truncated (checksum mismatch)")
    return pickle.loads(payload)


def latest_checkpoint(
    folder: str | Path, *, warn: Callable[[str], None] = print
) -> tuple[dict[str, Any], Path]:
    """The newest intact checkpoint of ``folder`` and its path.

    A corrupt or truncated checkpoint is reported through ``warn`` and skipped.

    Raises:
        CheckpointError: No intact checkpoint exists.
    """
    files = list_checkpoints(folder)
    if not files:
        raise CheckpointError(f"{folder} holds no checkpoint to resume from.")
    for path in files:
        try:
            state = _read(path)
        except (CheckpointError, pickle.UnpicklingError, EOFError) as error:
            warn(f"lfbd: warning: {error}; trying the previous checkpoint.")
            continue
        return state, path
    raise CheckpointError(f"Every checkpoint in {folder} is corrupt or truncated.")
