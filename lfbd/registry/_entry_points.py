"""Installed entry points, read once per state of the installation.

Reading a group's entry points scans the metadata of every distribution on
``sys.path``: tens of milliseconds each time, and one run looks up a dozen plugin
names (its environment, encoder, archive, emitters, steps and callbacks). Every
group is read in that one scan, and read again when the installation may have
changed: when ``sys.path`` changes, or one of its folders does (``pip install`` adds
a ``.dist-info`` folder to ``site-packages``, which changes the folder's
modification time; so does a run writing into a folder that is on ``sys.path``,
such as the current one).
"""

from __future__ import annotations

import functools
import importlib.metadata as metadata
import os
import sys
from typing import Any

#: The last scan: (the installation's state, every entry point, those of each group
#: asked for so far)
_cache: list[tuple[Any, Any, dict[str, tuple[metadata.EntryPoint, ...]]]] = []


def _modified(folder: str) -> int | None:
    try:
        return os.stat(folder or ".").st_mtime_ns
    except OSError:
        return None


def installed_entry_points(group: str) -> tuple[metadata.EntryPoint, ...]:
    """The entry points of ``group`` (e.g. ``"lfbd.encoders"``), as
    ``importlib.metadata.entry_points(group=group)`` lists them."""
    state = (
        metadata.entry_points,  # the lookup itself (replaced in tests)
        tuple((folder, _modified(folder)) for folder in sys.path),
    )
    if not _cache or _cache[0][0] != state:
        _cache[:] = [(state, metadata.entry_points(), {})]  # the one scan
    _, everything, by_group = _cache[0]
    if group not in by_group:
        by_group[group] = tuple(everything.select(group=group))
    return by_group[group]


def distribution_label(ep: metadata.EntryPoint) -> str:
    """``"name version"`` of the distribution that provides ``ep``."""
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "<unknown distribution>"
    return _label_of(dist)


@functools.cache
def _label_of(dist: metadata.Distribution) -> str:
    # Parsing a distribution's metadata costs milliseconds; the cached entry points
    # keep the same distribution objects, so each is parsed once.
    return f"{dist.metadata['Name']} {dist.version}"
