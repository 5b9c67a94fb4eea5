"""The run folder: created, locked, written and read back.

Created safely, locked while written, every file replaced atomically
([`lfbd.utils`][lfbd.utils]); [`load_run()`][lfbd.load_run] reads a
[`Run`][lfbd.Run] back without running any code.

The files of ``runs/<name>/`` are named by [`RunLayout`][lfbd.store.RunLayout]
(`lfbd.store._layout`), the one module that spells them.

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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import filelock
import pandas as pd

from lfbd.config._loading import load_config
from lfbd.envs import EnvironmentSpec
from lfbd.errors import LfbdError
from lfbd.store._archive_file import load_archive
from lfbd.store._encoder_files import EncoderFileError, load_encoder
from lfbd.store._layout import RunLayout
from lfbd.store._run_files import check_summary
from lfbd.store._trajectory_files import load_demos
from lfbd.trajectories import TrajectoryBatch
from lfbd.utils._atomic import atomic_write_text
from lfbd.utils._safe_read import (
    MAX_TEXT_BYTES,
    UnsafeFileError,
    check_regular_file,
    read_json,
)


class RunFolderError(LfbdError, ValueError):
    """A run folder cannot be used; the message names it and says what to do."""


class NotARunFolderError(LfbdError, FileNotFoundError):
    """The folder is missing, or holds no lfbd run (no ``config.yaml``, archive or
    encoder); the message names it and what is missing."""


class RunFolderBusyError(RunFolderError):
    """Another process holds the run folder's lock."""


class RunFolder:
    """The folder of one run, locked while this object holds it.

    Use `create()` for a new run and
    `open()` to continue or add to an existing one;
    both return a held folder. Release it with
    `release()` or a ``with`` block.

    Attributes:
        path: The folder.
    """

    def __init__(
        self, path: Path, lock: filelock.BaseFileLock, *, created: bool = False
    ) -> None:
        self.path = path
        self.layout = RunLayout(path)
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
        if overwrite and path.is_symlink():
            raise RunFolderError(
                f"Run folder {str(path)!r} is a symbolic link; --overwrite (overwrite="
                "True) empties only a real folder, never where a link points."
            )
        created = _make_folder(path)
        lock_was_there = RunLayout(path).lock.exists()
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
                        f"({_listing(leftovers)}); --overwrite (overwrite=True) only "
                        "empties folders of earlier lfbd runs. Choose another folder "
                        "(--out DIR; out= in Python)."
                    )
                folder._empty(leftovers)
            atomic_write_text(
                RunLayout(path).marker, json.dumps({"lfbd_version": _version()}) + "\n"
            )
        except BaseException:
            if not lock_was_there:  # a refused folder is left as it was found
                folder.layout.lock.unlink(missing_ok=True)
            folder.release()
            if created:
                with contextlib.suppress(OSError):
                    path.rmdir()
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
        layout = RunLayout(path)
        if not layout.config.is_file():
            raise RunFolderError(
                f"{str(path)!r} is not an lfbd run folder: no config.yaml."
            )
        folder = cls._acquire(path)
        older = layout.archive.is_file() or layout.checkpoints.is_dir()
        if older and not layout.marker.exists():  # a run from before the marker
            with contextlib.suppress(OSError):
                atomic_write_text(layout.marker, json.dumps({"lfbd_version": "old"}))
        return folder

    @classmethod
    def _acquire(cls, path: Path) -> RunFolder:
        lock = filelock.FileLock(str(RunLayout(path).lock), timeout=0)
        try:
            lock.acquire()
        except filelock.Timeout:
            raise RunFolderBusyError(
                f"Run folder {str(path)!r} is in use by another lfbd run "
                f"({_owner(path)}); wait for it to finish or choose another folder "
                "(--out DIR; out= in Python)."
            ) from None
        except OSError as error:
            raise RunFolderError(
                f"Run folder {str(path)!r} is not writable: {error.strerror or error}."
            ) from error
        try:
            atomic_write_text(
                RunLayout(path).lock_owner,
                f"host {socket.gethostname()}, PID {os.getpid()}\n",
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
                self.layout.lock_owner.unlink(missing_ok=True)
            self._lock.release()

    def discard(self, ours: Sequence[Path] = ()) -> None:
        """Releases a folder `create()` made, removing ``ours`` (what the run wrote
        before computing anything) and, when nothing else is left, its marker and
        the folder if `create()` made it."""
        for path in ours:
            path.unlink(missing_ok=True)
        if self.contents():
            self.release()
            return
        self.layout.marker.unlink(missing_ok=True)
        self.release()
        self.layout.lock.unlink(missing_ok=True)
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
        ours = RunLayout.BOOKKEEPING
        return sorted(p for p in self.path.iterdir() if p.name not in ours)

    def made_by_lfbd(self) -> bool:
        """Whether the folder holds lfbd's own marker (a folder of a run from before
        the marker existed gets one when it is next opened): what ``overwrite``
        needs before it empties anything. A ``config.yaml`` beside ``checkpoints/``
        is many tools' layout, not a sign of an lfbd run."""
        marker = self.layout.marker
        return marker.is_file() and not marker.is_symlink()

    def _occupied_message(self, leftovers: list[Path]) -> str:
        where = str(self.path)
        summary = self.layout.summary
        finished = False
        if summary.is_file():
            with contextlib.suppress(ValueError, OSError):
                figures = read_json(summary)
                finished = (
                    isinstance(figures, dict) and figures.get("completed") is True
                )
        checkpoints = self.layout.checkpoints
        resumable = checkpoints.is_dir() and any(
            checkpoints.glob(RunLayout.CHECKPOINT_GLOB)
        )
        if finished:
            state = "a finished run"
        elif resumable:
            state = "an unfinished run"
        else:
            state = f"files ({_listing(leftovers)})"
        resume = (
            f", continue it (--resume {where}; lfbd.resume({where!r}) in Python)"
            if resumable
            else ""
        )
        return (
            f"Run folder {where!r} already holds {state}; choose another folder "
            f"(--out DIR; out= in Python){resume}, or empty it first (--overwrite; "
            "overwrite=True in Python)."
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
        return RunLayout(path).lock_owner.read_text().strip() or "owner unknown"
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


def _read_metrics_and_summary(layout: RunLayout) -> tuple[pd.DataFrame, dict]:
    """``metrics.csv`` and ``summary.json`` (empty when missing)."""
    metrics_path, summary_path = layout.metrics, layout.summary
    try:
        if metrics_path.is_file():
            check_regular_file(metrics_path, MAX_TEXT_BYTES)
        metrics = pd.read_csv(metrics_path) if metrics_path.is_file() else None
    except (ValueError, OSError) as error:
        raise RunFolderError(f"{str(metrics_path)!r} is damaged: {error}") from error
    try:
        summary = read_json(summary_path) if summary_path.is_file() else {}
    except UnsafeFileError as error:
        raise RunFolderError(str(error)) from None
    except OSError as error:
        raise RunFolderError(f"{str(summary_path)!r} cannot be read: {error}") from None
    if not isinstance(summary, dict):
        raise RunFolderError(f"{str(summary_path)!r} is not a JSON object.")
    check_summary(summary, summary_path)
    return pd.DataFrame() if metrics is None else metrics, summary


def read_metrics(path: str | Path) -> pd.DataFrame:
    """A run folder's ``metrics.csv`` alone (empty when it has none yet), without
    loading the run.

    Raises:
        RunFolderError: The file is damaged; the message names it.
    """
    return _read_metrics_and_summary(RunLayout(path))[0]


def read_run_parts(
    path: str | Path, *, allow_import_targets: bool = False
) -> dict[str, Any]:
    """What [`load_run()`][lfbd.load_run] builds a run from, read from the folder
    ``path`` without running any code: ``config``, ``environment`` (rebuilt from the
    config), ``encoder``, ``archive``, ``metrics``, ``summary`` and ``demos``.

    Raises:
        NotARunFolderError: ``path`` does not exist, is not a folder, or is not a run
            folder.
        RunFolderError: A file of the folder is damaged, or the folder comes from an
            lfbd that pickled its encoder; the message names the file.
    """
    path = Path(path)
    layout = RunLayout(path)
    if not path.exists():
        raise NotARunFolderError(f"Run folder {str(path)!r} does not exist.")
    if not path.is_dir():
        raise NotARunFolderError(f"{str(path)!r} is a file, not a run folder.")
    if not layout.config.is_file():
        raise NotARunFolderError(
            f"{str(path)!r} is not an lfbd run folder: no config.yaml."
        )
    if not layout.encoder_json.is_file() and layout.legacy_encoder.is_file():
        raise RunFolderError(
            f"{str(path)!r} was written by an older lfbd that saved its encoder as a "
            "pickle (encoder.pkl), which can run arbitrary code when opened, so lfbd "
            "no longer opens it. If you made this folder yourself, convert it with: "
            f"lfbd convert-run {path} --trust-pickle"
        )
    for required in (layout.archive, layout.encoder_json):
        if not required.is_file():
            raise NotARunFolderError(
                f"{str(path)!r} is not an lfbd run folder: no {required.name}."
            )
    config = load_config(  # never the cluster the folder names
        layout.config,
        allow_import_targets=allow_import_targets,
        cluster_from_file="local",
    )
    environment = EnvironmentSpec(
        config.environment.name, config.environment.kwargs
    ).make()
    try:
        encoder = load_encoder(path)
    except EncoderFileError as error:
        raise RunFolderError(str(error)) from error
    try:
        archive = load_archive(layout.archive)
    except Exception as error:  # any damage of the file is reported by name
        raise RunFolderError(
            f"{str(layout.archive)!r} is damaged or not an lfbd archive "
            f"({type(error).__name__}: {error})."
        ) from error
    metrics, summary = _read_metrics_and_summary(layout)
    demos_path = layout.demos
    return {
        "config": config,
        "environment": environment,
        "encoder": encoder,
        "archive": archive,
        "metrics": metrics,
        "summary": summary,
        "demos": TrajectoryBatch.from_list(load_demos(demos_path))
        if demos_path.is_file()
        else environment.demos(),
    }
