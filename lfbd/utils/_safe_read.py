"""Bounded reading of the files people share: a reader opens only a regular file (a
FIFO or a device would hang it or never end), no larger than a limit, and an
``.npz`` only when its members, uncompressed, fit in memory (a few megabytes of
deflate can expand to gigabytes).

Every lfbd reader of a config, a run folder's files, a checkpoint or a demonstration
file goes through here; a refusal is one sentence naming the file.
"""

from __future__ import annotations

import json
import os
import stat
import zipfile
from pathlib import Path
from typing import Any

from lfbd.errors import LfbdError
from lfbd.utils._memory import available_memory

#: The largest JSON or YAML file lfbd reads (configs, summaries, encoder headers).
MAX_TEXT_BYTES = 64 * 2**20
#: Deepest nesting of objects and arrays accepted in a JSON text (as for YAML).
MAX_JSON_DEPTH = 64


class UnsafeFileError(LfbdError, ValueError):
    """A file is not a regular file, or is larger than lfbd reads.

    Attributes:
        reason: What is wrong, without the file's name (``"is not UTF-8 text"``).
    """

    def __init__(self, path: str | Path, reason: str) -> None:
        super().__init__(f"{str(path)!r} {reason}.")
        self.reason = reason


def check_regular_file(path: str | Path, limit: int | None = None) -> int:
    """Refuses ``path`` unless it is a regular file (symbolic links followed) of at
    most ``limit`` bytes (default: half the memory available); returns its size.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        UnsafeFileError: A FIFO, a device, a folder, or too large.
    """
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise UnsafeFileError(path, f"cannot be read: {reason}") from None
    if not stat.S_ISREG(info.st_mode):
        raise UnsafeFileError(
            path,
            "is not a regular file (a FIFO, a device or a folder), which lfbd "
            "does not read",
        )
    if limit is None:
        available = available_memory()
        limit = available // 2 if available is not None else 2**34
    if info.st_size > limit:
        raise UnsafeFileError(
            path,
            f"is {info.st_size / 2**20:.0f} MiB, more than the "
            f"{limit / 2**20:.0f} MiB lfbd reads of such a file",
        )
    return int(info.st_size)


def read_text(path: str | Path, limit: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        UnsafeFileError: Not a regular file, too large, or not UTF-8.
    """
    check_regular_file(path, limit)
    with open(path, "rb") as handle:
        data = handle.read(limit + 1)  # the file may have grown since
    if len(data) > limit:
        raise UnsafeFileError(path, f"is larger than {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise UnsafeFileError(path, "is not a UTF-8 text file") from None


def check_npz(path: str | Path) -> None:
    """Refuses an ``.npz`` file that is not a regular file, or whose members would
    take more than half the available memory once uncompressed (their sizes are
    read from the zip directory, before anything is decompressed).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        UnsafeFileError: Not a regular file, not a zip, or too large uncompressed.
    """
    check_regular_file(path)
    try:
        with zipfile.ZipFile(path) as archive:
            total = sum(member.file_size for member in archive.infolist())
    except (zipfile.BadZipFile, OSError, ValueError) as error:
        raise UnsafeFileError(
            path, f"is damaged or not an .npz file ({type(error).__name__})"
        ) from None
    available = available_memory()
    limit = available // 2 if available is not None else 2**34
    if total > limit:
        raise UnsafeFileError(
            path,
            f"would take {total / 2**30:.1f} GiB once uncompressed, more than half "
            f"the {2 * limit / 2**30:.1f} GiB of memory available",
        )


class TreeCycleError(LfbdError, ValueError):
    """A parsed tree holds itself (a YAML alias inside its own anchor)."""


def measure_tree(value: Any) -> tuple[int, int]:
    """Nodes and nesting depth of parsed JSON or YAML (dicts, lists, scalars; a
    scalar is one node of depth 0), a shared sub-tree counted once per use.

    Each distinct container is measured once (memoised by identity) and without
    recursion, so a YAML document of 10^9 expanded nodes, or a chain of aliases
    nested thousands deep, is measured in time linear in its text.

    Raises:
        TreeCycleError: A container holds itself.
    """
    if not isinstance(value, dict | list):
        return 1, 0
    sizes: dict[int, tuple[int, int]] = {}
    on_path: set[int] = set()  # the containers whose children are being measured

    def children(node: Any) -> list[Any]:
        items = [*node.keys(), *node.values()] if isinstance(node, dict) else node
        return [child for child in items if isinstance(child, dict | list)]

    stack: list[tuple[Any, bool]] = [(value, False)]
    while stack:
        node, measured_children = stack.pop()
        key = id(node)
        if measured_children:
            on_path.discard(key)
            inner = [sizes[id(child)] for child in children(node)]
            scalars = len(node) * (2 if isinstance(node, dict) else 1) - len(inner)
            sizes[key] = (
                1 + scalars + sum(size for size, _ in inner),
                1 + max((depth for _, depth in inner), default=0),
            )
            continue
        if key in sizes:
            continue
        on_path.add(key)
        stack.append((node, True))
        for child in children(node):
            if id(child) in on_path:
                raise TreeCycleError
            if id(child) not in sizes:
                stack.append((child, False))
    return sizes[id(value)]


def parse_json(text: str, source: str | Path) -> Any:
    """Parses the JSON ``text`` of ``source`` (a file name, for messages).

    Raises:
        UnsafeFileError: Not valid JSON, or nested deeper than `MAX_JSON_DEPTH`
            (Python's parser would raise ``RecursionError`` on deep enough text).
    """
    try:
        value = json.loads(text)
    except RecursionError:
        value = None
        too_deep = True
    except json.JSONDecodeError as error:
        raise UnsafeFileError(
            source,
            f"is not valid JSON: {error.msg} (line {error.lineno}, column "
            f"{error.colno})",
        ) from None
    else:
        too_deep = measure_tree(value)[1] > MAX_JSON_DEPTH
    if too_deep:
        raise UnsafeFileError(
            source,
            f"is nested deeper than {MAX_JSON_DEPTH} levels, which lfbd does not read",
        )
    return value


def read_json(path: str | Path, limit: int = MAX_TEXT_BYTES) -> Any:
    """The parsed JSON of a regular UTF-8 file of at most ``limit`` bytes.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        UnsafeFileError: Not a regular file, too large, not UTF-8, not valid JSON
            or nested too deeply; the message names ``path``.
    """
    return parse_json(read_text(path, limit), path)


def read_npz(path: str | Path) -> dict[str, Any]:
    """Every array of the ``.npz`` file ``path`` (`check_npz()` first, then
    ``allow_pickle=False``).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        UnsafeFileError: `check_npz()` refuses it, or numpy cannot read it: a
            stranger's bytes can make numpy's zip, deflate and header parsers raise
            almost anything, and each is the same answer, a damaged file.
    """
    import numpy as np

    check_npz(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {key: npz[key] for key in npz.files}
    except Exception as error:
        raise UnsafeFileError(
            path, f"is damaged or not a plain .npz file ({type(error).__name__})"
        ) from None


def json_member(arrays: dict[str, Any], key: str, path: str | Path) -> Any:
    """The parsed JSON held as the 0-d string array ``arrays[key]`` of the ``.npz``
    file ``path`` (an lfbd header), or None when there is no such string.

    Raises:
        UnsafeFileError: The string is not valid JSON or nests too deeply.
    """
    raw = arrays.get(key)
    if raw is None or raw.dtype.kind != "U" or raw.ndim != 0:
        return None
    return parse_json(str(raw), path)
