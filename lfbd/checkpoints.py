"""Resumable checkpoints of a run, written atomically and checked on reading.

A checkpoint file ``RUN_DIR/checkpoints/checkpoint-<iteration>.pkl`` starts with one
header line, ``lfbd-checkpoint 2 <payload sha256> <config identity>``, followed by
the payload: the zlib-compressed pickle of the run loop's state (archive, scheduler
with its emitters, every RNG, the metrics so far). The config identity
(:attr:`lfbd.config.ExperimentConfig.identity`) ties the checkpoint to its run, so a
checkpoint left by another config is never resumed.

A checkpoint is written to a temporary file, fsynced and renamed, and the previous
checkpoints are deleted only once the new one is complete, so a kill at any moment
leaves at least one intact checkpoint. Reading verifies the checksum and falls back
to the previous checkpoint when the newest is corrupt or truncated. Files in the
folder that are not named like checkpoints are ignored with a warning.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import re
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = [
    "CheckpointError",
    "latest_checkpoint",
    "list_checkpoints",
    "write_checkpoint",
]

_MAGIC = b"lfbd-checkpoint"
_FORMAT = b"2"
_NAME = re.compile(r"checkpoint-(\d+)\.pkl")


class CheckpointError(RuntimeError):
    """No usable checkpoint; the message says where and why."""


def list_checkpoints(
    folder: str | Path, *, warn: Callable[[str], None] | None = None
) -> list[Path]:
    """Checkpoint files of ``folder``, newest first.

    Files whose names do not have the form ``checkpoint-<iteration>.pkl`` (a
    renamed copy, an editor's backup) are skipped and reported through ``warn``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = []
    for path in folder.iterdir():
        match = _NAME.fullmatch(path.name)
        if match and path.is_file():
            found.append((int(match.group(1)), path))
        elif warn is not None and not path.name.endswith(".tmp"):
            warn(f"lfbd: warning: ignoring {path}: not a checkpoint file name.")
    return [path for _, path in sorted(found, reverse=True)]


def write_checkpoint(
    folder: str | Path,
    iteration: int,
    state: dict[str, Any],
    *,
    identity: str,
    keep: int = 2,
) -> Path:
    """Writes ``state`` as checkpoint ``iteration`` and keeps the newest ``keep``.

    Args:
        folder: The checkpoints folder (created if missing).
        iteration: Number of batches done; orders the checkpoints.
        state: The run loop's state (picklable).
        identity: The run's config identity, recorded in the header.
        keep: How many checkpoints to keep, newest first.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    payload = zlib.compress(pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL), 1)
    digest = hashlib.sha256(payload).hexdigest()
    header = b" ".join([_MAGIC, _FORMAT, digest.encode(), identity.encode()])
    path = folder / f"checkpoint-{iteration:07d}.pkl"
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        handle.write(header + b"\n")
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


def _header(raw: bytes, path: Path) -> tuple[str, str, bytes]:
    """``(payload digest, config identity, payload)`` of a checkpoint's bytes."""
    line, sep, payload = raw.partition(b"\n")
    parts = line.split(b" ")
    if not sep or len(parts) != 4 or parts[0] != _MAGIC:
        raise CheckpointError(f"{path} has no lfbd checkpoint header (truncated?)")
    if parts[1] != _FORMAT:
        raise CheckpointError(
            f"{path} was written by another lfbd version (format {parts[1].decode()})"
        )
    return parts[2].decode(), parts[3].decode(), payload


def _read(path: Path, identity: str | None) -> dict[str, Any]:
    digest, owner, payload = _header(path.read_bytes(), path)
    if identity is not None and owner != identity:
        raise CheckpointError(f"{path} belongs to another run's config")
    if hashlib.sha256(payload).hexdigest() != digest:
        raise CheckpointError(f"{path} is corrupt or truncated (checksum mismatch)")
    return pickle.loads(zlib.decompress(payload))


def latest_checkpoint(
    folder: str | Path,
    *,
    identity: str | None = None,
    warn: Callable[[str], None] = print,
) -> tuple[dict[str, Any], Path]:
    """The newest intact checkpoint of ``folder`` (of the config ``identity``, when
    given) and its path.

    A corrupt, truncated or foreign checkpoint is reported through ``warn`` and
    skipped.

    Raises:
        CheckpointError: No such checkpoint exists.
    """
    files = list_checkpoints(folder, warn=warn)
    if not files:
        raise CheckpointError(f"{folder} holds no checkpoint to resume from.")
    for path in files:
        try:
            state = _read(path, identity)
        except (CheckpointError, pickle.UnpicklingError, EOFError, zlib.error) as error:
            warn(f"lfbd: warning: {error}; trying the previous checkpoint.")
            continue
        return state, path
    raise CheckpointError(
        f"No checkpoint in {folder} is intact and belongs to this run's config.yaml."
    )
