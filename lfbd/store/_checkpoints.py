"""Resumable checkpoints of a run, written atomically, signed and checked on reading.

A checkpoint file ``RUN_DIR/checkpoints/checkpoint-<iteration>.pkl`` starts with one
header line, ``lfbd-checkpoint 3 <payload sha256> <config identity> <signature>``,
followed by the payload: the zlib-compressed pickle of the run loop's state (archive,
scheduler with its emitters, every RNG, the metrics so far). The config identity
([`lfbd.config.ExperimentConfig.identity`][lfbd.config.ExperimentConfig.identity]) ties
the checkpoint to its run, so a checkpoint left by another config is never resumed.

A pickle can run any code when it is loaded, and anyone can compute a SHA-256, so the
checksum only detects damage. The signature is an HMAC-SHA256 of the header's fields
under a secret key kept in this user's config directory
(`key_path()`, created on first use with mode 0600, as
Jupyter keeps its notebook-trust secret): a checkpoint is unpickled only when its
signature matches, that is, when this user wrote it, unless the caller says it trusts
the file (``lfbd run --resume RUN --trust-checkpoint``).

A checkpoint is written atomically ([`lfbd.utils`][lfbd.utils]), and the previous
checkpoints are deleted only once the new one is complete, so a kill at any moment
leaves at least one intact checkpoint. Reading verifies the checksum and falls back
to the previous checkpoint when the newest is corrupt or truncated. Files in the
folder that are not named like checkpoints are ignored with a warning.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import pickle
import re
import secrets
import stat
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lfbd.errors import LfbdError
from lfbd.store._layout import RunLayout
from lfbd.utils._atomic import TEMPORARY_SUFFIX, atomic_path, make_folder
from lfbd.utils._safe_read import UnsafeFileError, check_regular_file

_MAGIC = b"lfbd-checkpoint"
_FORMAT = b"3"
_NAME = re.compile(RunLayout.CHECKPOINT_REGEX)


class CheckpointError(LfbdError, RuntimeError):
    """No usable checkpoint; the message says where and why."""


class CheckpointSignatureError(CheckpointError):
    """A checkpoint intact by its checksum but not signed with this user's key."""


def key_path() -> Path:
    """Where this user's checkpoint-signing key lives: ``$LFBD_CONFIG_DIR``, else
    ``$XDG_CONFIG_HOME/lfbd``, else ``~/.config/lfbd``; file ``checkpoint.key``."""
    folder = os.environ.get("LFBD_CONFIG_DIR")
    if not folder:
        base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(
            os.path.expanduser("~"), ".config"
        )
        folder = os.path.join(base, "lfbd")
    return Path(folder) / "checkpoint.key"


def _key() -> bytes:
    """This user's signing key, created (mode 0600) on first use.

    The key is refused, naming it, when it is a symbolic link (it could point at any
    file), not a regular file, readable or writable by others than its owner (they
    could forge checkpoints), or damaged; and when its folder cannot be made.

    Raises:
        CheckpointError: The key cannot be made or is unsafe; the message says why.
    """
    path = key_path()
    what = f"The key that signs checkpoints ({str(path)!r})"
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    except FileExistsError:  # made before (or by another process meanwhile)
        fd = None
    except OSError as error:
        raise CheckpointError(
            f"{what} cannot be created ({error.strerror or error}); set "
            "LFBD_CONFIG_DIR to a folder you can write."
        ) from None
    if fd is not None:
        with os.fdopen(fd, "w") as handle:
            handle.write(secrets.token_hex(32) + "\n")
    elif not path.parent.is_dir():  # mkdir(exist_ok=True) met a file
        raise CheckpointError(
            f"{what} cannot be created ({str(path.parent)!r} is not a folder); set "
            "LFBD_CONFIG_DIR to a folder you can write."
        )
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as error:
        reason = (
            "is a symbolic link, which lfbd never signs with"
            if path.is_symlink()
            else f"cannot be read ({error.strerror or error})"
        )
        raise CheckpointError(f"{what} {reason}; delete it.") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise CheckpointError(f"{what} is not a regular file; delete it.")
        if info.st_mode & 0o077 or info.st_uid != os.getuid():
            raise CheckpointError(
                f"{what} can be read or changed by other users (mode "
                f"{stat.S_IMODE(info.st_mode):o}), who could then forge checkpoints; "
                f"run: chmod 600 {path}"
            )
        key = os.read(fd, 4096).decode("ascii", "replace").strip()
    finally:
        os.close(fd)
    if len(key) < 32:
        raise CheckpointError(f"{what} is damaged; delete it.")
    return key.encode()


def check_key() -> None:
    """Makes (on first use) and checks the signing key, for a run to call before its
    search: a key that cannot be used would stop the run at its first checkpoint.

    Raises:
        CheckpointError: As `_key()`.
    """
    _key()


def _signature(digest: str, identity: str) -> str:
    message = b" ".join([_MAGIC, _FORMAT, digest.encode(), identity.encode()])
    return hmac.new(_key(), message, hashlib.sha256).hexdigest()


def _signed_header(digest: str, identity: str) -> bytes:
    """The header line (without its newline), signed with this user's key."""
    signature = _signature(digest, identity)
    return b" ".join(
        [_MAGIC, _FORMAT, digest.encode(), identity.encode(), signature.encode()]
    )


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
        elif warn is not None and not path.name.endswith(TEMPORARY_SUFFIX):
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
    make_folder(folder)
    payload = zlib.compress(pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL), 1)
    header = _signed_header(hashlib.sha256(payload).hexdigest(), identity)
    path = folder / RunLayout.CHECKPOINT_PATTERN.format(iteration=iteration)
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        handle.write(header + b"\n")
        handle.write(payload)
    for old in list_checkpoints(folder)[keep:]:
        old.unlink(missing_ok=True)
    return path


def _header(raw: bytes, path: Path) -> tuple[str, str, str, bytes]:
    """``(payload digest, config identity, signature, payload)`` of a checkpoint."""
    line, sep, payload = raw.partition(b"\n")
    parts = line.split(b" ")
    if not sep or len(parts) < 2 or parts[0] != _MAGIC:
        raise CheckpointError(f"{path} has no lfbd checkpoint header (truncated?)")
    if parts[1] != _FORMAT or len(parts) != 5:
        raise CheckpointError(
            f"{path} was written by another lfbd version "
            f"(format {parts[1].decode('ascii', 'replace')})"
        )
    try:
        digest, identity, signature = (part.decode("ascii") for part in parts[2:])
    except UnicodeDecodeError:
        raise CheckpointError(f"{path} has a damaged header (not ASCII)") from None
    return digest, identity, signature, payload


def _read(path: Path, identity: str | None, trust: bool) -> dict[str, Any]:
    try:
        check_regular_file(path)
    except UnsafeFileError as error:
        raise CheckpointError(str(error)) from None
    digest, owner, signature, payload = _header(path.read_bytes(), path)
    if identity is not None and owner != identity:
        raise CheckpointError(f"{path} belongs to another run's config")
    if hashlib.sha256(payload).hexdigest() != digest:
        raise CheckpointError(f"{path} is corrupt or truncated (checksum mismatch)")
    if not trust and not hmac.compare_digest(signature, _signature(digest, owner)):
        raise CheckpointSignatureError(
            f"Checkpoint {path} is not signed with your key ({key_path()}): another "
            "user or machine wrote it (or it was altered), and unpickling it could "
            "run arbitrary code, so it was not opened. If you trust it, resume with "
            "--trust-checkpoint."
        )
    return pickle.loads(zlib.decompress(payload))


def checkpoint_identity(raw: bytes, label: str) -> str:
    """The config identity a checkpoint's header names (nothing is unpickled).

    Raises:
        CheckpointError: ``raw`` has no lfbd checkpoint header (``label`` names it).
    """
    return _header(raw, Path(label))[1]


def countersign(raw: bytes, label: str) -> bytes:
    """A checkpoint's bytes re-signed with this user's key.

    For checkpoints that arrive from a process this user started elsewhere (a sweep's
    Ray task on another node, whose key differs), received over a channel this user
    trusts: the checksum is verified, nothing is unpickled.

    Raises:
        CheckpointError: ``raw`` is not an intact checkpoint (``label`` names it).
    """
    digest, identity, _, payload = _header(raw, Path(label))
    if hashlib.sha256(payload).hexdigest() != digest:
        raise CheckpointError(f"{label} is corrupt or truncated (checksum mismatch)")
    return _signed_header(digest, identity) + b"\n" + payload


def signed_by_you(path: str | Path, identity: str | None = None) -> bool:
    """Whether the checkpoint file is intact, carries this user's signature and
    (when given) belongs to the config ``identity``; read without unpickling."""
    path = Path(path)
    try:
        check_regular_file(path)
        digest, owner, signature, payload = _header(path.read_bytes(), path)
    except (CheckpointError, UnsafeFileError, OSError):
        return False
    return (
        (identity is None or owner == identity)
        and hashlib.sha256(payload).hexdigest() == digest
        and hmac.compare_digest(signature, _signature(digest, owner))
    )


def latest_checkpoint(
    folder: str | Path,
    *,
    identity: str | None = None,
    warn: Callable[[str], None] = print,
    trust: bool = False,
) -> tuple[dict[str, Any], Path]:
    """The newest intact checkpoint of ``folder`` (of the config ``identity``, when
    given) and its path.

    A corrupt, truncated or foreign checkpoint is reported through ``warn`` and
    skipped, and so is one that this user did not sign (nothing of it is unpickled
    unless ``trust``): an older checkpoint of this user's is taken instead.

    Raises:
        CheckpointSignatureError: No intact checkpoint is signed with this user's
            key, and one is signed with another (and ``trust`` is False).
        CheckpointError: No such checkpoint exists.
    """
    files = list_checkpoints(folder, warn=warn)
    if not files:
        raise CheckpointError(f"{folder} holds no checkpoint to resume from.")
    unsigned: CheckpointSignatureError | None = None
    for path in files:
        try:
            state = _read(path, identity, trust)
        except CheckpointSignatureError as error:
            unsigned = unsigned or error
            warn(f"lfbd: warning: {error}; trying the previous checkpoint.")
            continue
        except (CheckpointError, pickle.UnpicklingError, EOFError, zlib.error) as error:
            warn(f"lfbd: warning: {error}; trying the previous checkpoint.")
            continue
        return state, path
    if unsigned is not None:
        raise unsigned
    raise CheckpointError(
        f"No checkpoint in {folder} is intact and belongs to this run's config.yaml."
    )
