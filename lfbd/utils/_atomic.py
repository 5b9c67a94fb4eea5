"""Atomic file writes: the one writer every lfbd file goes through.

A file is written to a temporary name in its own folder, flushed to disk (``fsync``),
renamed over the target, and the folder itself is flushed, so that the rename survives
a power cut. A kill at any moment leaves either the old file or the new one, never
half of one; if writing fails, the temporary file is removed and the target is left
as it was.

Example:

```python
from lfbd.utils._atomic import atomic_path, atomic_write_text

with atomic_path(folder / "plot.png") as tmp:
    fig.savefig(tmp, format="png")
atomic_write_text(folder / "summary.json", text)
```
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from lfbd.errors import LfbdError

#: How the temporary files of a write end (readers of a folder skip them).
TEMPORARY_SUFFIX = ".tmp"

_UMASK = os.umask(0)
os.umask(_UMASK)


class SymlinkedFolderError(LfbdError, ValueError):
    """A folder lfbd makes inside a folder the user named is a symbolic link, which
    lfbd never writes through."""


def make_folder(path: str | Path) -> Path:
    """Creates ``path`` (parents included) as a real folder, for the folders lfbd
    names itself inside the user's (``RUN/checkpoints``, ``RUN/search``,
    ``RUN/export``, ...): a symbolic link there would make lfbd write, or delete,
    wherever the link points.

    Raises:
        SymlinkedFolderError: ``path`` is a symbolic link.
    """
    path = Path(path)
    if path.is_symlink():
        raise SymlinkedFolderError(
            f"{str(path)!r} is a symbolic link (to {os.readlink(path)!r}); lfbd writes "
            "only into real folders inside the one you named. Remove the link."
        )
    path.mkdir(parents=True, exist_ok=True)
    return path


def refuse_links(path: str | Path, inside: str | Path) -> None:
    """Refuses ``path`` when it, or a folder on the way to it from ``inside`` (the run
    folder the user named, which may itself be a link), is a symbolic link: lfbd
    would write wherever the link points. Nothing is said of a ``path`` that is not
    inside ``inside`` (a place the user chose).

    Raises:
        SymlinkedFolderError: Naming the link.
    """
    path, inside = Path(path).absolute(), Path(inside).absolute()
    if not path.is_relative_to(inside):
        return
    for part in reversed([path, *path.parents][: len(path.relative_to(inside).parts)]):
        if part.is_symlink():
            raise SymlinkedFolderError(
                f"{str(part)!r} is a symbolic link (to {os.readlink(part)!r}); lfbd "
                "writes only into real folders inside the one you named. Remove the "
                "link."
            )


def fsync_folder(folder: str | Path) -> None:
    """Flushes the entries of ``folder`` (a rename into it) to disk."""
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path next to ``path`` that replaces ``path`` when the block ends.

    The block writes the temporary file; when it ends, the file is fsynced, given the
    mode an ordinary ``open()`` would have given it, renamed onto ``path``, and the
    folder is fsynced. If the block raises, ``path`` is left as it was and the
    temporary file is removed.
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX
    )
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
        fsync_folder(path.parent)
    except OSError as error:
        if error.errno is None or error.filename == str(path):
            raise
        # Disk full, quota: named by the file the user asked for, not the
        # temporary one (a writer to an open handle names no file at all).
        raise OSError(error.errno, error.strerror, str(path)) from error
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` atomically (see `atomic_path()`)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Writes ``text`` (UTF-8) to ``path`` atomically (see `atomic_path()`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def save_figure(fig: Any, path: str | Path, *, dpi: int = 110) -> Path:
    """Saves the matplotlib figure ``fig`` to ``path`` atomically (the format from
    the suffix, PNG without one) and closes it; returns ``path``."""
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    return path
