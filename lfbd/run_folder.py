"""A run folder: created safely, locked while written, every file replaced atomically.

Layout of ``runs/<name>/``::

    .lfbd-run          marker: this folder was made by lfbd (JSON: lfbd version)
    .lfbd.lock         held (``filelock``) while a run writes the folder
    .lfbd.lock.owner   host and PID of the holder, for the message a second run gets
    config.yaml        the fully resolved config
    demos.npz          the demonstrations the encoder was fitted on
    encoder.pkl        the fitted encoder
    archive.npz        the archive (see :mod:`lfbd.storage`)
    metrics.csv        one row per iteration
    summary.json       the run's figures; ``completed`` says whether the budget is spent
    *.png              plots
    checkpoints/       resumable state while the run is unfinished

Rules a user can rely on:

- A run never writes into a folder that already holds files unless asked to
  (``overwrite=True`` / ``--overwrite``), and then only into a folder lfbd made,
  which is emptied first so that nothing of the earlier run remains.
- Two runs never write the same folder at once: the second fails at once, naming the
  holder's host and PID.
- Every file is written to a temporary name and renamed into place, so a kill leaves
  either the old file or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

import filelock

__all__ = [
    "LOCK_NAME",
    "MARKER_NAME",
    "RunFolder",
    "RunFolderBusyError",
    "RunFolderError",
    "atomic_path",
    "atomic_write_text",
]

MARKER_NAME = ".lfbd-run"
LOCK_NAME = ".lfbd.lock"
_OWNER_NAME = LOCK_NAME + ".owner"
_BOOKKEEPING = {MARKER_NAME, LOCK_NAME, _OWNER_NAME}
_UMASK = os.umask(0)
os.umask(_UMASK)


class RunFolderError(ValueError):
    """A run folder cannot be used; the message names it and says what to do."""


class RunFolderBusyError(RunFolderError):
    """Another process holds the run folder's lock."""


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path next to ``path`` that replaces ``path`` when the block ends.

    If the block raises, ``path`` is left as it was and the temporary file removed.

    Example::

        with atomic_path(folder / "plot.png") as tmp:
            fig.savefig(tmp, format="png")
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # as an ordinary open() would have made it
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Writes ``text`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


class RunFolder:
    """The folder of one run, locked while this object holds it.

    Use :meth:`create` for a new run and :meth:`open` to continue or add to an
    existing one; both return a held folder. Release it with :meth:`release` or a
    ``with`` block.

    Attributes:
        path: The folder.
    """

    def __init__(
        self, path: Path, lock: filelock.BaseFileLock, *, created: bool = False
    ) -> None:
        self.path = path
        self._lock = lock
        self._created = created

    # -- acquiring -------------------------------------------------------------

    @classmethod
    def create(cls, path: str | Path, *, overwrite: bool = False) -> RunFolder:
        """Creates (or takes over an empty) run folder and locks it.

        Args:
            path: The folder; created with its parents if missing.
            overwrite: Empty a folder that holds an earlier lfbd run first.

        Raises:
            RunFolderError: ``path`` is a file or cannot be created or written, holds
                files (and ``overwrite`` is False, or it is not a folder lfbd made),
                or another run holds it.
        """
        path = Path(path)
        created = _make_folder(path)
        folder = cls._acquire(path)
        folder._created = created
        try:
            leftovers = folder.contents()
            if leftovers:
                if not overwrite:
                    raise RunFolderError(folder._occupied_message(leftovers))
                if not folder.made_by_lfbd():
                    raise RunFolderError(
                        f"Run folder {str(path)!r} holds files that lfbd did not write "
                        f"({_listing(leftovers)}); --overwrite only empties folders "
                        "of earlier lfbd runs. Choose another --out."
                    )
                folder._empty(leftovers)
            atomic_write_text(
                path / MARKER_NAME, json.dumps({"lfbd_version": _version()}) + "\n"
            )
        except BaseException:
            folder.release()
            raise
        return folder

    @classmethod
    def open(cls, path: str | Path) -> RunFolder:
        """Locks an existing run folder (to resume it or add outputs to it).

        Raises:
            RunFolderError: ``path`` is not a folder with a ``config.yaml``, or
                another run holds it.
        """
        path = Path(path)
        if not (path / "config.yaml").is_file():
            raise RunFolderError(
                f"{str(path)!r} is not an lfbd run folder: no config.yaml."
            )
        return cls._acquire(path)

    @classmethod
    def _acquire(cls, path: Path) -> RunFolder:
        lock = filelock.FileLock(str(path / LOCK_NAME), timeout=0)
        try:
            lock.acquire()
        except filelock.Timeout:
            raise RunFolderBusyError(
                f"Run folder {str(path)!r} is in use by another lfbd run "
                f"({_owner(path)}); wait for it to finish or choose another --out."
            ) from None
        except OSError as error:
            raise RunFolderError(
                f"Run folder {str(path)!r} is not writable: {error.strerror or error}."
            ) from error
        try:
            atomic_write_text(
                path / _OWNER_NAME, f"host {socket.gethostname()}, PID {os.getpid()}\n"
            )
        except OSError as error:
            lock.release()
            raise RunFolderError(
                f"Run folder {str(path)!r} is not writable: {error.strerror or error}."
            ) from error
        return cls(path, lock)

    def release(self) -> None:
        """Releases the lock (idempotent)."""
        if self._lock.is_locked:
            with contextlib.suppress(OSError):
                (self.path / _OWNER_NAME).unlink(missing_ok=True)
            self._lock.release()

    def discard(self) -> None:
        """Releases a folder that :meth:`create` made and nothing was written to:
        its marker goes, and the folder too if :meth:`create` made it."""
        if self.contents():
            self.release()
            return
        (self.path / MARKER_NAME).unlink(missing_ok=True)
        self.release()
        (self.path / LOCK_NAME).unlink(missing_ok=True)
        if self._created:
            with contextlib.suppress(OSError):
                self.path.rmdir()

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    # -- what is in it -----------------------------------------------------------

    def contents(self) -> list[Path]:
        """Entries of the folder other than lfbd's marker and lock files, sorted."""
        return sorted(p for p in self.path.iterdir() if p.name not in _BOOKKEEPING)

    def made_by_lfbd(self) -> bool:
        """Whether the folder holds an lfbd run (its marker, or the config and
        archive or checkpoints of a run from before the marker existed)."""
        if (self.path / MARKER_NAME).is_file():
            return True
        config = (self.path / "config.yaml").is_file()
        return config and any(
            (self.path / name).exists() for name in ("archive.npz", "checkpoints")
        )

    def _occupied_message(self, leftovers: list[Path]) -> str:
        where = str(self.path)
        summary = self.path / "summary.json"
        finished = False
        if summary.is_file():
            with contextlib.suppress(ValueError, OSError):
                finished = json.loads(summary.read_text()).get("completed") is True
        checkpoints = self.path / "checkpoints"
        resumable = checkpoints.is_dir() and any(checkpoints.glob("checkpoint-*.pkl"))
        if finished:
            state = "a finished run"
        elif resumable:
            state = "an unfinished run"
        else:
            state = f"files ({_listing(leftovers)})"
        resume = f", --resume {where} to continue it" if resumable else ""
        return (
            f"Run folder {where!r} already holds {state}; choose another --out"
            f"{resume}, or pass --overwrite to empty it first."
        )

    def _empty(self, leftovers: list[Path]) -> None:
        for entry in leftovers:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()


def _make_folder(path: Path) -> bool:
    """Creates ``path`` if needed; returns whether it did."""
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"Run folder {str(path)!r} is a file, not a folder.")
    existed = path.is_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RunFolderError(
            f"Cannot create run folder {str(path)!r}: {error.strerror or error}."
        ) from error
    if not os.access(path, os.W_OK | os.X_OK):
        raise RunFolderError(f"Run folder {str(path)!r} is not writable.")
    return not existed


def _owner(path: Path) -> str:
    try:
        return (path / _OWNER_NAME).read_text().strip() or "owner unknown"
    except OSError:
        return "owner unknown"


def _listing(entries: list[Path], limit: int = 4) -> str:
    names = [p.name + ("/" if p.is_dir() else "") for p in entries]
    more = f", … ({len(names) - limit} more)" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lfbd")
    except PackageNotFoundError:  # pragma: no cover - a source checkout
        return "unknown"
