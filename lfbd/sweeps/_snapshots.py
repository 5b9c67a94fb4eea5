"""Moving run folders between a sweep's driver and its Ray sweep workers.

A sweep worker sends its finished run back as packed files
(`pack_run_folder()` / `unpack_run_folder()`), and each new checkpoint of an
unfinished run to the driver's `SnapshotStore` (through the `ShipCheckpoints`
callback), so that a run started again resumes where the lost one stopped. See
[`lfbd.sweeps`][lfbd.sweeps] for the whole picture.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lfbd.callbacks import Callback, RunContext
from lfbd.store._checkpoints import (
    CheckpointError,
    checkpoint_identity,
    countersign,
    list_checkpoints,
    signed_by_you,
)
from lfbd.store._layout import RunLayout
from lfbd.store._run_folder import RunFolder, RunFolderError
from lfbd.utils._atomic import (
    TEMPORARY_SUFFIX,
    SymlinkedFolderError,
    atomic_write_bytes,
    make_folder,
)

#: How deep a packed run folder's files may lie (``search/x.csv`` is 2).
_PACK_DEPTH = 3
_LOCKS = (RunLayout.LOCK, RunLayout.LOCK_OWNER)


def pack_run_folder(path: str | Path, *, checkpoints: bool = False) -> dict[str, bytes]:
    """The files of a run folder as ``{relative/posix/name: bytes}``, to move a run
    between machines (a sweep worker sends its run back this way).

    Lock files are left out, and ``checkpoints/`` unless ``checkpoints``.
    """
    path = Path(path)
    files: dict[str, bytes] = {}
    for entry in sorted(path.rglob("*")):
        relative = entry.relative_to(path)
        if not entry.is_file() or entry.is_symlink():
            continue
        if relative.name in _LOCKS or relative.name.endswith(TEMPORARY_SUFFIX):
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
    folders = {
        "/".join(n.split("/")[:i]) for n in files for i in range(1, n.count("/") + 1)
    }
    for name in files:
        parts = name.split("/")
        if (
            not name
            or name.startswith("/")
            or "\\" in name
            or any(ord(c) < 32 for c in name)
            or any(part in ("", ".", "..") for part in parts)
            or any(len(part.encode("utf-8", "surrogatepass")) > 255 for part in parts)
            or len(parts) > _PACK_DEPTH
            or parts[-1] in _LOCKS
            or name in folders  # both a file and the folder of another
        ):
            raise RunFolderError(
                f"Refusing to unpack {name[:80]!r} into {str(path)!r}: not a plain "
                "file name inside the run folder."
            )
    for name, data in files.items():
        *folder_parts, _ = name.split("/")
        try:
            for depth in range(1, len(folder_parts) + 1):  # never through a link
                make_folder(path.joinpath(*folder_parts[:depth]))
            atomic_write_bytes(path.joinpath(*name.split("/")), data)
        except SymlinkedFolderError as error:
            raise RunFolderError(str(error)) from None
        except OSError as error:
            raise RunFolderError(
                f"Cannot unpack {name!r} into {str(path)!r}: {error.strerror or error}."
            ) from None


_CHECKPOINT = re.compile(RunLayout.CHECKPOINT_REGEX)

#: The files a resumable snapshot of a run folder holds besides its checkpoint.
SNAPSHOT_FILES = (RunLayout.CONFIG, RunLayout.DEMOS)


def snapshot_of(path: Path, checkpoint: Path) -> dict[str, bytes]:
    """What a run folder needs to be resumed elsewhere: its config, its
    demonstrations and one checkpoint, as packed files."""
    files = {name: (path / name).read_bytes() for name in SNAPSHOT_FILES}
    files[f"checkpoints/{checkpoint.name}"] = checkpoint.read_bytes()
    return files


class SnapshotStore:
    """Body of the actor on the driver's node that keeps each unfinished run's
    newest checkpoint in the run's folder of the sweep, and the news for the
    driver's log.

    It trusts only what the driver planned (``plan``: each run's key, its folder on
    the driver's machine and its config's identity), never what a task says: a call
    naming another folder, or a checkpoint of another config, is refused and told
    in the news. What a compromised task can still do is written in the security
    page: send a checkpoint of its own run's config that resumes to wrong results.
    """

    def __init__(self, plan: dict[str, tuple[str, str]] | None = None) -> None:
        self.news: list[tuple[str, str]] = []
        self._fresh: set[str] = set()
        self._plan = dict(plan or {})

    def _planned(self, key: str, folder: str) -> tuple[Path, str] | None:
        """The run's planned folder and identity, or None (told in the news) when
        ``key`` and ``folder`` are not a run the driver planned."""
        planned = self._plan.get(key)
        if planned is None or planned[0] != folder:
            self.news.append((key, f"refused a request for {folder!r}: not planned"))
            return None
        return Path(planned[0]), planned[1]

    def snapshot(self, key: str, folder: str, identity: str) -> dict[str, bytes] | None:
        """The run folder's config, demonstrations and newest checkpoint, when it
        holds a checkpoint of the run's planned config signed with this user's
        key."""
        planned = self._planned(key, folder)
        if planned is None:
            return None
        path, identity = planned
        newest = list_checkpoints(RunLayout(path).checkpoints)
        if not newest:
            return None
        if not signed_by_you(newest[0], identity=identity):
            self.news.append(
                (key, f"ignoring {newest[0]}: not this run's, or not signed by you")
            )
            return None
        if not all((path / name).is_file() for name in SNAPSHOT_FILES):
            return None
        return snapshot_of(path, newest[0])

    def put(self, key: str, folder: str, files: dict[str, bytes]) -> None:
        """Writes a task's snapshot into the run's planned folder: its checkpoint
        countersigned when it is of the run's config, the older ones removed (the
        newest two are kept)."""
        planned = self._planned(key, folder)
        if planned is None:
            return
        path, identity = planned
        checkpoints = [n for n in files if n.startswith("checkpoints/")]
        if len(checkpoints) != 1 or not _CHECKPOINT.fullmatch(checkpoints[0][12:]):
            self.news.append((key, "refused a snapshot without one checkpoint"))
            return
        try:
            theirs = checkpoint_identity(files[checkpoints[0]], checkpoints[0])
        except CheckpointError:
            theirs = None
        if theirs != identity:
            self.news.append((key, "refused a checkpoint of another config"))
            return
        if key not in self._fresh:  # the first snapshot of this session
            RunFolder.create(path, overwrite=True).release()
            self._fresh.add(key)
        for name, data in files.items():
            if name.startswith("checkpoints/"):
                target = RunLayout(path).checkpoints / Path(name).name
                target.parent.mkdir(exist_ok=True)
                atomic_write_bytes(target, countersign(data, f"{key} {name}"))
            elif name in SNAPSHOT_FILES:
                atomic_write_bytes(path / name, data)
        for old in list_checkpoints(RunLayout(path).checkpoints)[2:]:
            old.unlink(missing_ok=True)
        checkpoint = next(n for n in files if n.startswith("checkpoints/"))
        self.news.append((key, f"checkpoint {Path(checkpoint).stem} kept"))

    def tell(self, key: str, message: str) -> None:
        self.news.append((key, message))

    def drain(self) -> list[tuple[str, str]]:
        news, self.news = self.news, []
        return news


class ShipCheckpoints(Callback):
    """Sends every new checkpoint of the run in a task to the snapshot store."""

    def __init__(self, store: Any, key: str, folder: str) -> None:
        self.store = store
        self.key = key
        self.folder = folder
        self.sent: str | None = None

    def on_iteration(self, run: RunContext, record: dict[str, Any]) -> None:
        if run.path is None:
            return
        newest = list_checkpoints(RunLayout(run.path).checkpoints)
        if not newest or newest[0].name == self.sent:
            return
        import ray

        files = snapshot_of(run.path, newest[0])
        ray.get(self.store.put.remote(self.key, self.folder, files))
        self.sent = newest[0].name
