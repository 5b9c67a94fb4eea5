"""A config as a plain tree, before it is validated: read from YAML, its ``base:``
chain merged, its relative paths anchored to its file's folder, and the plugins it
names listed (without loading them).

[`lfbd.config.load_config()`][lfbd.config.load_config] validates such a tree into an
[`ExperimentConfig`][lfbd.config.ExperimentConfig]; ``lfbd experiments`` and
``lfbd ablate --dry-run`` read trees to say what a config needs.

YAML is read with `lfbd.utils._safe_yaml.load()`: plain data only, bounded nesting and
alias expansion, and no interpolation (a shared file cannot pull environment
variables or other files into a config).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lfbd.config import _catalog as catalog
from lfbd.config._overrides import Override, merge
from lfbd.errors import LfbdError
from lfbd.registry import _plugins as plugins
from lfbd.utils import _safe_yaml as safe_yaml
from lfbd.utils._safe_read import UnsafeFileError, read_text


class ConfigError(LfbdError, ValueError):
    """A config is malformed; the message is one sentence naming the key or file.

    Attributes:
        key: Where in the section at fault the error lies, when known (e.g.
            ``("m",)`` for ``encoder.m``), so that the caller can name the override
            that set it.
    """

    def __init__(self, message: str, *, key: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.key = key


def experiment_names() -> dict[str, Path]:
    """The config file of every experiment lfbd knows by name
    ([`lfbd.config`][lfbd.config]: ``./experiments``, then lfbd's and each
    plugin's), e.g. ``planning-multimodal``."""
    return {name: entry.path for name, entry in catalog.experiments().items()}


def config_path(source: str | Path) -> Path:
    """The YAML file ``source`` names: a path, or a shipped experiment's name.

    Raises:
        ConfigError: Neither an existing YAML file nor a known experiment (the
            message suggests the closest name).
    """
    path = Path(source)
    if path.suffix in {".yaml", ".yml"} or path.exists():
        if path.is_dir():
            raise ConfigError(f"Config {str(path)!r} is a folder, not a YAML file.")
        if not path.is_file():
            raise ConfigError(f"Config file {str(path)!r} does not exist.")
        return path
    names = experiment_names()
    if str(source) in names:
        return names[str(source)]
    close = difflib.get_close_matches(str(source), sorted(names), n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise ConfigError(
        f"{str(source)!r} is neither a YAML file nor a known experiment.{hint} "
        f"Known experiments: {', '.join(sorted(names)) or 'none'}."
    ) from catalog.ExperimentNotFoundError(str(source))


def read_yaml_mapping(path: Path, what: str = "Config file") -> dict[str, Any]:
    """The top-level mapping of a YAML file, read with `lfbd.utils._safe_yaml.load()`.

    Raises:
        ConfigError: An unreadable file, invalid YAML, nesting or aliases beyond the
            limits of `lfbd.utils._safe_yaml`, an empty file or a top level
            that is not a mapping; the message starts with ``what`` and the path.
    """
    label = f"{what} {str(path)!r}"
    if path.is_dir():
        raise ConfigError(f"{label} is a folder, not a YAML file.")
    try:
        text = read_text(path)
    except UnsafeFileError as error:
        raise ConfigError(f"{label} {error.reason}.") from error
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise ConfigError(f"{label} cannot be read: {reason}.") from error
    try:
        raw = safe_yaml.load(text, label)
    except safe_yaml.UnsafeYAMLError as error:
        raise ConfigError(str(error)) from error
    if raw is None:
        raise ConfigError(f"{label} is empty.")
    if not isinstance(raw, dict):
        raise ConfigError(f"{label} must hold a mapping at top level.")
    return raw


def anchor_paths(tree: dict[str, Any], folder: Path) -> dict[str, Any]:
    """Makes the relative ``demos.path`` a config file names absolute, from
    ``folder`` (the file's own), so a config means the same demonstrations wherever
    it is run from, as its ``base:`` does; a path given with ``--set`` (or in Python)
    resolves from the working directory (`anchor_override()`). A callback's
    ``log_dir`` is not a path of the config's: it is relative to the run folder.
    Returns ``tree``, changed in place."""
    demos = tree.get("demos")
    if isinstance(demos, dict) and isinstance(demos.get("path"), str):
        path = demos["path"]
        if path and not Path(path).is_absolute():
            demos["path"] = str(folder / path)
    return tree


def anchor_override(override: Override, folder: Path) -> Override:
    """``override`` with the relative demonstrations path it sets (``demos.path``
    or ``demos``) made absolute from ``folder``, as `anchor_paths()` does for a
    file. Other overrides are returned as they are."""
    head, *rest = override.path
    if override.delete or head != "demos" or rest not in ([], ["path"]):
        return override
    value = copy.deepcopy(override.value)
    demos = anchor_paths({"demos": {"path": value} if rest else value}, folder)
    anchored = demos["demos"]["path"] if rest else demos["demos"]
    return dataclasses.replace(override, value=anchored)


def load_config_tree(path: Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """A config file as a plain dict, its ``base:`` chain merged (see
    `lfbd.config._overrides.merge()`), not yet validated."""
    path = path.resolve()
    if path in seen:
        raise ConfigError(f"Config {str(path)!r} includes itself through 'base'.")
    raw = anchor_paths(read_yaml_mapping(path), path.parent)
    base = raw.pop("base", None)
    if base is None:
        return raw
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{str(path)!r}: 'base' must be a file name, got {base!r}.")
    parent_path = path.parent / base
    if not parent_path.is_file() and not parent_path.is_dir():
        # `base: planning-multimodal` names a shipped experiment.
        names = experiment_names()
        if base in names:
            parent_path = names[base]
    if parent_path.is_dir():
        raise ConfigError(f"{str(path)!r}: base {base!r} is a folder, not a YAML file.")
    if not parent_path.is_file():
        raise ConfigError(
            f"{str(path)!r}: base {base!r} is neither a file next to it nor a known "
            "experiment."
        )
    parent = load_config_tree(parent_path, (*seen, path))
    return merge(parent, raw)


def _named_environment(spec: Any) -> str | None:
    """The environment name a constraint or ``demos.environment`` spec names
    (an experiment name stands for its environment); None when it names none."""
    if isinstance(spec, Mapping):
        spec = spec.get("name")
    if not isinstance(spec, str) or not spec:
        return None
    if spec in plugins.available("environments"):
        return spec
    experiment = experiment_names().get(spec)
    if experiment is None:
        return spec
    try:
        section = load_config_tree(experiment).get("environment")
    except ConfigError:
        return None
    return _named_environment(section)


def named_plugins(tree: Mapping[str, Any]) -> list[tuple[str, str]]:
    """``(group, name)`` of every plugin a config tree names, read, not loaded.

    Args:
        tree: A config as a plain mapping, not yet validated (e.g. from
            [`load_config_tree()`][lfbd.config.load_config_tree]).
    """
    found: list[tuple[str, str]] = []

    def add(group: str, section: Any) -> None:
        name = section.get("name") if isinstance(section, Mapping) else None
        if isinstance(name, str) and name:
            found.append((group, name))

    add("environments", tree.get("environment"))
    add("encoders", tree.get("encoder"))
    add("archives", tree.get("archive"))
    add("evaluators", tree.get("evaluator"))
    add("evaluators", tree.get("constraint_evaluator"))
    for group, key in (("emitters", "emitters"), ("callbacks", "callbacks")):
        sections = tree.get(key)
        for section in sections if isinstance(sections, list) else []:
            add(group, section)
    demos = tree.get("demos")
    specs = list(tree.get("constraints") or [])
    if isinstance(demos, Mapping):
        specs.append(demos.get("environment"))
    for spec in specs:
        if (name := _named_environment(spec)) is not None:
            found.append(("environments", name))
    return list(dict.fromkeys(found))


def missing_plugins(tree: Mapping[str, Any]) -> list[str]:
    """The plugins a config tree names that are not installed, each as
    ``"encoder 'vae'"``."""
    return [
        f"{group[:-1]} {name!r}"
        for group, name in named_plugins(tree)
        if ":" not in name and name not in plugins.available(group)
    ]
