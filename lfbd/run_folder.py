"""The run folder: created, locked, written and read back.

Created safely, locked while written, every file replaced atomically; [`Run`][lfbd.Run]
is a run in memory and [`load_run()`][lfbd.load_run] reads one back without running any
code.

The files of ``runs/<name>/`` are named by [`RunLayout`][lfbd.layout.RunLayout]
(`lfbd.layout`), the one module that spells them.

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
import pickle
import shutil
import socket
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import filelock
import numpy as np
import pandas as pd
import yaml
from ribs.archives import ArchiveBase

from lfbd.config import ExperimentConfig, load_config
from lfbd.encoders import Encoder, EncoderFileError, load_encoder, save_encoder
from lfbd.envs import Environment, EnvironmentSpec, Rollouts
from lfbd.layout import RunLayout
from lfbd.storage import load_archive, save_archive
from lfbd.trajectories import TrajectoryBatch
from lfbd.trajectory_files import load_demos

__all__ = [
    "EXTRA_FIELDS",
    "LOCK_NAME",
    "MARKER_NAME",
    "Run",
    "RunFolder",
    "RunFolderBusyError",
    "RunFolderError",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "convert_pickled_run",
    "free_stem",
    "is_complete",
    "is_finished",
    "load_run",
    "pack_run_folder",
    "read_summary",
    "resimulate",
    "unpack_run_folder",
    "write_config",
    "write_demos",
    "write_search_outputs",
    "write_search_results",
    "write_summary",
]

MARKER_NAME = RunLayout.MARKER
LOCK_NAME = RunLayout.LOCK
_OWNER_NAME = RunLayout.LOCK_OWNER
_BOOKKEEPING = RunLayout.BOOKKEEPING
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

    Example:

    ```python
    with atomic_path(folder / "plot.png") as tmp:
        fig.savefig(tmp, format="png")
    ```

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


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` atomically (see `atomic_path()`)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Writes ``text`` to ``path`` atomically (see `atomic_path()`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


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
                        f"({_listing(leftovers)}); --overwrite (overwrite=True) only "
                        "empties folders of earlier lfbd runs. Choose another folder "
                        "(--out DIR; out= in Python)."
                    )
                folder._empty(leftovers)
            atomic_write_text(
                RunLayout(path).marker, json.dumps({"lfbd_version": _version()}) + "\n"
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
        if not RunLayout(path).config.is_file():
            raise RunFolderError(
                f"{str(path)!r} is not an lfbd run folder: no config.yaml."
            )
        return cls._acquire(path)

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

    def discard(self) -> None:
        """Releases a folder that `create()` made
        and nothing was written to: its marker goes, and the folder too if
        `create()` made it."""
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
        return sorted(p for p in self.path.iterdir() if p.name not in _BOOKKEEPING)

    def made_by_lfbd(self) -> bool:
        """Whether the folder holds an lfbd run (its marker, or the config and
        archive or checkpoints of a run from before the marker existed)."""
        if self.layout.marker.is_file():
            return True
        config = self.layout.config.is_file()
        return config and any(
            path.exists() for path in (self.layout.archive, self.layout.checkpoints)
        )

    def _occupied_message(self, leftovers: list[Path]) -> str:
        where = str(self.path)
        summary = self.layout.summary
        finished = False
        if summary.is_file():
            with contextlib.suppress(ValueError, OSError):
                finished = json.loads(summary.read_text()).get("completed") is True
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


# -- the run and its files -----------------------------------------------------------

#: Fields every elite stores besides solution, objective and measures:
#: ``rollout_seed`` is the seed its rollout ran with, so that re-simulating an elite
#: of a stochastic environment gives back the trajectory that was encoded.
EXTRA_FIELDS: dict[str, tuple[tuple[int, ...], Any]] = {
    "valid": ((), np.bool_),
    "log_likelihood": ((), np.float64),
    "rollout_seed": ((), np.uint64),
}


def resimulate(
    environment: Environment, solutions: np.ndarray, seeds: np.ndarray | None
) -> Rollouts:
    """Rolls out ``(n, param_dim)`` elites again with their ``(n,)`` rollout seeds
    (None for archives from before elites kept them: unseeded)."""
    if seeds is not None:
        seeds = np.asarray(seeds, dtype=np.uint64)
    return environment.evaluate(solutions, seeds)


@dataclass
class Run:
    """A finished (or loaded) run.

    Attributes:
        config: The resolved experiment config.
        environment: The environment, rebuilt from the config's spec.
        encoder: The fitted encoder.
        archive: The ribs archive; elites carry ``valid`` and ``log_likelihood``.
        metrics: One row per iteration (see ``metrics.csv``).
        summary: The figures of ``summary.json``.
        path: The run folder, or None for a run kept in memory only.
        demos: The demonstrations the encoder was fitted on.
    """

    config: ExperimentConfig
    environment: Environment
    encoder: Encoder
    archive: ArchiveBase
    metrics: pd.DataFrame
    summary: dict[str, Any]
    path: Path | None = None
    demos: Any = field(default=None, repr=False)
    _valid_states: TrajectoryBatch | None = field(default=None, repr=False)

    def valid_trajectories(self) -> TrajectoryBatch:
        """States of every valid elite, in the order of ``archive.data()``.

        The elites are re-simulated on the first call and the result is kept, so the
        analysis and the plots of a run simulate them once.
        """
        if self._valid_states is None:
            data = self.archive.data()
            valid = data["valid"].astype(bool)
            seeds = data.get("rollout_seed")
            self._valid_states = resimulate(
                self.environment,
                data["solution"][valid],
                None if seeds is None else seeds[valid],
            ).states
        return self._valid_states


def read_summary(path: str | Path) -> dict[str, Any] | None:
    """The run's ``summary.json``, or None when it has none or it is not JSON."""
    summary = RunLayout(Path(path)).summary
    if not summary.is_file():
        return None
    try:
        figures = json.loads(summary.read_text())
    except (OSError, ValueError):
        return None
    return figures if isinstance(figures, dict) else None


def is_finished(path: str | Path) -> bool:
    """Whether the run in ``path`` is done: search complete and no post-run step
    (analysis, plots) pending. What ``lfbd ablate`` asks before running a cell."""
    figures = read_summary(path)
    return (
        figures is not None
        and figures.get("completed", True) is not False
        and not figures.get("pending")
    )


def is_complete(path: str | Path) -> bool:
    """Whether the run in ``path`` finished its search (its ``summary.json`` says
    ``completed``)."""
    path = Path(path)
    try:
        return json.loads(RunLayout(path).summary.read_text()).get("completed") is True
    except (OSError, ValueError, AttributeError):
        return False


def write_demos(demos: TrajectoryBatch, path: Path) -> None:
    """Writes the demonstrations the encoder was fitted on as ``demos.npz``."""
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        arrays: dict[str, Any] = {f"demo_{i:04d}": d for i, d in enumerate(demos)}
        np.savez_compressed(handle, **arrays)


def write_config(config: ExperimentConfig, path: Path) -> None:
    atomic_write_text(
        RunLayout(path).config, yaml.safe_dump(config.to_dict(), sort_keys=False)
    )


def write_summary(summary: dict[str, Any], path: Path) -> None:
    """Writes ``summary.json`` into the run folder ``path`` atomically."""
    atomic_write_text(RunLayout(path).summary, json.dumps(summary, indent=2) + "\n")


def write_search_outputs(result: Run, path: Path) -> None:
    """Writes what the search produced: archive and encoder, then the summary
    (``metrics.csv`` is the ``metrics-csv`` callback's)."""
    config = result.config
    save_archive(
        RunLayout(path).archive,
        result.archive,
        archive_type=config.archive.name,
        archive_kwargs=config.archive.kwargs,
        encoder=config.encoder.name,
        measure_space=result.encoder.measure_space,
        extra_fields=EXTRA_FIELDS,
        qd_score_offset=result.environment.qd_score_offset,
    )
    save_encoder(result.encoder, config.encoder.name, path, writer=atomic_path)
    # Written last: a run folder with a summary holds a whole search.
    write_summary(result.summary, path)


#: How deep a packed run folder's files may lie (``search/x.csv`` is 2).
_PACK_DEPTH = 3


def pack_run_folder(path: str | Path, *, checkpoints: bool = False) -> dict[str, bytes]:
    """The files of a run folder as ``{relative/posix/name: bytes}``, to move a run
    between machines (a sweep's Ray task sends its run back this way).

    Lock files are left out, and ``checkpoints/`` unless ``checkpoints``.
    """
    path = Path(path)
    files: dict[str, bytes] = {}
    for entry in sorted(path.rglob("*")):
        relative = entry.relative_to(path)
        if not entry.is_file() or entry.is_symlink():
            continue
        if relative.name in (LOCK_NAME, _OWNER_NAME) or relative.name.endswith(".tmp"):
            continue
        if relative.parts[0] == RunLayout.CHECKPOINTS and not checkpoints:
            continue
        if len(relative.parts) <= _PACK_DEPTH:
            files[relative.as_posix()] = entry.read_bytes()
    return files


def unpack_run_folder(files: Mapping[str, bytes], path: str | Path) -> None:
    """Writes what `pack_run_folder()` gave into the
    folder ``path``, each file atomically.

    Raises:
        RunFolderError: A name that is not a plain relative path inside the folder
            (absolute, ``..``, a backslash, too deep, or a lock file's name).
    """
    path = Path(path)
    for name in files:
        parts = name.split("/")
        if (
            not name
            or name.startswith("/")
            or "\\" in name
            or any(part in ("", ".", "..") for part in parts)
            or len(parts) > _PACK_DEPTH
            or parts[-1] in (LOCK_NAME, _OWNER_NAME)
        ):
            raise RunFolderError(
                f"Refusing to unpack {name!r} into {str(path)!r}: not a plain file "
                "name inside the run folder."
            )
    for name, data in files.items():
        target = path.joinpath(*name.split("/"))
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, data)


def free_stem(folder: Path, stem: str) -> str:
    """``stem``, or ``stem-2``, ``stem-3``, ... if files of that stem exist in
    ``folder`` (so that no search overwrites another)."""
    candidate, k = stem, 1
    while any(folder.glob(f"{candidate}.*")):
        k += 1
        candidate = f"{stem}-{k}"
    return candidate


def write_search_results(folder: str | Path, stem: str, frame) -> str:
    """Writes a search's results as ``<stem>.csv`` and ``<stem>.json`` in ``folder``
    (``RUN/search`` by default) under a stem no earlier search used; returns it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem = free_stem(folder, stem)
    with atomic_path(folder / f"{stem}.csv") as tmp:
        frame.to_csv(tmp, index=False)
    records = frame.to_json(orient="records", indent=1)
    atomic_write_text(folder / f"{stem}.json", records)
    return stem


def load_run(path: str | Path, *, allow_import_targets: bool = False) -> Run:
    """Reads a run folder written by `run()`.

    Nothing in the folder can make Python run code: the config is YAML and must name
    registered plugins, the encoder is JSON plus ``.npz``
    ([`load_encoder()`][lfbd.encoders.load_encoder]), the archive and demonstrations
    ``.npz`` read with ``allow_pickle=False``.

    Args:
        path: The run folder.
        allow_import_targets: Let its ``config.yaml`` name ``"module:attr"`` import
            targets (only for folders you made yourself).

    Returns:
        A [`Run`][lfbd.Run] whose ``archive`` is a ribs archive with fields ``valid``
        and ``log_likelihood``, ``encoder`` the fitted encoder and ``environment``
        rebuilt from the config.

    Raises:
        FileNotFoundError: ``path`` is not a run folder.
        lfbd.run_folder.RunFolderError: A file of the folder is damaged (truncated,
            empty or of another kind), or the folder comes from an lfbd that pickled
            its encoder; the message names the file.
        lfbd.config.ConfigError: ``config.yaml`` is not a valid config.
    """
    path = Path(path)
    layout = RunLayout(path)
    if not layout.config.is_file():
        raise FileNotFoundError(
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
            raise FileNotFoundError(
                f"{str(path)!r} is not an lfbd run folder: no {required.name}."
            )
    config = load_config(layout.config, allow_import_targets=allow_import_targets)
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
    metrics_path, summary_path = layout.metrics, layout.summary
    try:
        metrics = (
            pd.read_csv(metrics_path) if metrics_path.is_file() else pd.DataFrame()
        )
    except (ValueError, OSError) as error:
        raise RunFolderError(f"{str(metrics_path)!r} is damaged: {error}") from error
    try:
        summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    except (ValueError, OSError) as error:
        raise RunFolderError(
            f"{str(summary_path)!r} is not valid JSON: {error}"
        ) from error
    demos_path = layout.demos
    return Run(
        config=config,
        environment=environment,
        encoder=encoder,
        archive=archive,
        metrics=metrics,
        summary=summary,
        path=path,
        demos=TrajectoryBatch.from_list(load_demos(demos_path))
        if demos_path.is_file()
        else environment.demos(),
    )


def convert_pickled_run(path: str | Path) -> Path:
    """Rewrites the ``encoder.pkl`` of a run folder made by an older lfbd as
    ``encoder.json`` + ``encoder.npz`` and removes the pickle.

    Unpickling runs whatever code the file holds: call this only on folders you made
    yourself (``lfbd convert-run RUN --trust-pickle``).

    Returns:
        The folder.
    """
    with RunFolder.open(path) as folder:
        pickled = folder.layout.legacy_encoder
        if not pickled.is_file():
            raise RunFolderError(
                f"{str(folder.path)!r} holds no encoder.pkl to convert."
            )
        config = load_config(folder.layout.config)
        with open(pickled, "rb") as handle:
            encoder = pickle.load(handle)  # the user vouched for this file
        if not isinstance(encoder, Encoder):
            raise RunFolderError(
                f"{str(pickled)!r} holds a {type(encoder).__name__}, not an encoder."
            )
        save_encoder(encoder, config.encoder.name, folder.path, writer=atomic_path)
        pickled.unlink()
        return folder.path
