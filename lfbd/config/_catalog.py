"""The experiments and sweeps lfbd knows by name, and where each comes from.

They are looked for in these sources, the first one winning a name:

1. ``./experiments`` in the working directory: your own;
2. every entry point of the group ``lfbd.experiments``: lfbd's own
   (``lfbd = "lfbd.experiments"``, the planning task) and each installed plugin's
   (``highway = "lfbd_highway:experiments"``), in the order of their names.

An entry point's value names a folder and is read without importing anything:
``package`` is the package's own folder, ``package:folder`` a folder inside it. In every
source, ``<group>/<name>.yaml`` is the experiment ``<group>-<name>``
(``planning/multimodal.yaml`` is ``planning-multimodal``) and ``ablations/<name>.yaml``
the sweep ``<name>``.

A plugin ships its experiments as package data and declares the group in its
``pyproject.toml``:

```toml
[project.entry-points."lfbd.experiments"]
highway = "lfbd_highway:experiments"

[tool.setuptools.package-data]
lfbd_highway = ["experiments/*/*.yaml"]
```
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
from dataclasses import dataclass
from pathlib import Path

from lfbd.errors import LfbdError
from lfbd.registry._entry_points import installed_entry_points

#: The entry-point group through which packages ship experiments and sweeps.
ENTRY_POINT_GROUP = "lfbd.experiments"
#: The folder of a source that holds sweeps rather than experiments.
SWEEPS_FOLDER = "ablations"


class ExperimentNotFoundError(LfbdError, LookupError):
    """No source ships an experiment of this name (its plugin may not be
    installed)."""


@dataclass(frozen=True)
class Source:
    """A folder of experiments and sweeps.

    Attributes:
        name: ``"./experiments"`` or the entry point's name (``"lfbd"``,
            ``"highway"``).
        distribution: The package that declared it (``"lfbd-highway"``), or ``""``
            for the working directory's.
        folder: The folder.
    """

    name: str
    distribution: str
    folder: Path


@dataclass(frozen=True)
class Entry:
    """One experiment or sweep: its name, its YAML file and its source."""

    name: str
    path: Path
    source: Source


def _folder_of(value: str) -> Path | None:
    """The folder an entry point's value names, found without importing it."""
    package, _, inside = value.partition(":")
    try:
        spec = importlib.util.find_spec(package.strip())
    except (ImportError, ValueError):
        return None
    locations = list(spec.submodule_search_locations or []) if spec else []
    if not locations:
        return None
    folder = Path(locations[0]).joinpath(*inside.strip().split("/"))
    return folder if folder.is_dir() else None


def _entry_points() -> list[importlib.metadata.EntryPoint]:
    return list(installed_entry_points(ENTRY_POINT_GROUP))


def sources() -> list[Source]:
    """The sources, in the order they are searched (see the module docstring).

    The working directory's ``experiments/`` is left out when it is a package's
    own (lfbd's source checkout), so that it is listed under the package's name.
    """
    shipped = []
    ordered = sorted(
        _entry_points(), key=lambda point: (point.name != "lfbd", point.name)
    )
    for point in ordered:
        folder = _folder_of(point.value)
        if folder is not None:
            distribution = point.dist.name if point.dist is not None else ""
            shipped.append(Source(point.name, distribution, folder))
    own = Path.cwd() / "experiments"
    if own.is_dir() and all(not own.samefile(s.folder) for s in shipped):
        return [Source("./experiments", "", own), *shipped]
    return shipped


def experiments() -> dict[str, Entry]:
    """Every experiment by name: ``<group>/<name>.yaml`` of each source."""
    entries: dict[str, Entry] = {}
    for source in sources():
        for path in sorted(source.folder.glob("*/*.yaml")):
            if path.parent.name != SWEEPS_FOLDER:
                name = f"{path.parent.name}-{path.stem}"
                entries.setdefault(name, Entry(name, path, source))
    return entries


def sweeps() -> dict[str, Entry]:
    """Every sweep by name: ``ablations/<name>.yaml`` of each source."""
    entries: dict[str, Entry] = {}
    for source in sources():
        for path in sorted((source.folder / SWEEPS_FOLDER).glob("*.yaml")):
            entries.setdefault(path.stem, Entry(path.stem, path, source))
    return entries
