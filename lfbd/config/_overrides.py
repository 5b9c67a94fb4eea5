"""Composing a config: ``base:`` files and overrides, with config-group semantics.

A *plugin section* (``environment``, ``encoder``, ``archive``, ``evaluator``, every
entry of ``emitters``) is a config group in Hydra's sense: its ``name`` picks the
plugin, and the other keys are that plugin's parameters. So when a file with
``base:``, an override or a sweep cell gives a section another ``name``, the section
starts empty: the base's keys belonged to another plugin and are not inherited. A
section whose ``name`` stays the same is merged key by key.

Overrides, as on the command line (``--set``):

- ``encoder.m=4``, ``emitters.0.sigma=0.3`` set one key (values are YAML);
  ``emitters.1={name: iso-line}`` appends an entry at the end of a list;
- ``encoder.name=kmeans-topm`` switches the plugin: the section becomes
  ``{name: kmeans-topm}``. Within one list of overrides a section's ``name`` is
  applied before its other keys, so ``encoder.n_clusters=20 encoder.name=kmeans-topm``
  works in either order;
- ``'encoder={name: kmeans-topm, n_clusters: 20}'`` replaces the whole section;
- ``~encoder.m`` removes one key (Hydra's syntax); removing a key that is not there
  is an error, unless the same overrides switched that section to another plugin
  (the key went with the old plugin).

Example:

```python
from lfbd.config._overrides import apply_overrides, parse_override

tree = {"encoder": {"name": "gmm-topm", "n_components": 20, "m": 6}}
apply_overrides(tree, [parse_override("encoder.name=kmeans-topm"),
                       parse_override("encoder.n_clusters=20")])
# {'encoder': {'name': 'kmeans-topm', 'n_clusters': 20}}
```

"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from lfbd.errors import LfbdError
from lfbd.utils import _safe_yaml as safe_yaml

#: Top-level keys holding one plugin section.
SECTIONS: frozenset[str] = frozenset(
    {"environment", "encoder", "archive", "evaluator", "constraint_evaluator"}
)
#: Top-level keys holding a list of plugin sections.
LIST_SECTIONS: frozenset[str] = frozenset({"emitters", "callbacks"})

_MISSING = object()


class OverrideError(LfbdError, ValueError):
    """An override cannot be parsed or applied; the message names it."""


@dataclass(frozen=True)
class Override:
    """One override.

    Attributes:
        key: Dotted path, list entries by index (``emitters.0.sigma``).
        value: The new value (ignored when ``delete``).
        delete: Remove ``key`` instead of setting it (``~key``).
        source: How to name the override in messages, e.g. ``--set encoder.m=4``.
        from_file: It was read from a file (a sweep's cells and ``set:``), not
            given by the user: it may not choose what only the user may (the Ray
            cluster to join).
    """

    key: str
    value: Any = None
    delete: bool = False
    source: str = ""
    from_file: bool = False

    @property
    def path(self) -> tuple[str, ...]:
        return tuple(self.key.split("."))

    def describe(self) -> str:
        if self.source:
            return self.source
        return f"~{self.key}" if self.delete else f"{self.key}={self.value!r}"


def parse_override(text: str, source: str | None = None) -> Override:
    """Parses ``key=value`` (YAML value) or ``~key``.

    Args:
        text: The override as typed.
        source: Its name in messages; default ``override 'text'``.

    Raises:
        OverrideError: Not of the form ``key=value`` / ``~key``, or the value is not
            valid YAML.
    """
    text = str(text)
    label = source if source is not None else f"override {text!r}"
    stripped = text.strip()
    if stripped.startswith("~"):
        key = stripped[1:].strip()
        if not key or "=" in key:
            raise OverrideError(f"{label}: a removal is written ~key, e.g. ~encoder.m.")
        return Override(_check_key(key, label), delete=True, source=label)
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise OverrideError(f"{label} is not of the form key=value (or ~key).")
    try:
        value = safe_yaml.load(raw, label) if raw.strip() else None
    except safe_yaml.UnsafeYAMLError as error:
        raise OverrideError(str(error)) from error
    return Override(_check_key(key.strip(), label), value, source=label)


def _check_key(key: str, label: str) -> str:
    if any(not part for part in key.split(".")):
        raise OverrideError(f"{label}: {key!r} is not a dotted key.")
    return key


def as_overrides(
    overrides: Mapping[str, Any] | Sequence[str | Override] | None,
    source: str | None = None,
) -> list[Override]:
    """Normalises the accepted override forms to a list of
    [`Override`][lfbd.config.Override].

    Args:
        overrides: ``{"encoder.m": 4, "~encoder.n_components": None}``, a sequence of
            ``"key=value"`` / ``"~key"`` strings, [`Override`][lfbd.config.Override]
            objects, or None.
        source: Prefix of each override's name in messages (e.g. ``--set`` or a sweep
            file's cell); default ``override``.
    """
    if not overrides:
        return []
    result = []
    if isinstance(overrides, Mapping):
        for key, value in overrides.items():
            key = str(key)
            delete = key.startswith("~")
            clean = key[1:] if delete else key
            shown = f"~{clean}" if delete else f"{clean}={value!r}"
            label = f"{source} {shown}" if source else f"override {shown}"
            result.append(
                Override(_check_key(clean, label), value, delete=delete, source=label)
            )
        return result
    for item in overrides:
        if isinstance(item, Override):
            result.append(item)
        else:
            result.append(parse_override(item, f"{source} {item}" if source else None))
    return result


def _section_path(path: tuple[str, ...]) -> tuple[str, ...] | None:
    """The plugin section ``path`` lies in (``("encoder",)``, ``("emitters", "0")``)."""
    if path and path[0] in SECTIONS:
        return path[:1]
    if len(path) >= 2 and path[0] in LIST_SECTIONS and path[1].lstrip("-").isdigit():
        return path[:2]
    return None


def merge(base: Any, update: Any, path: tuple[str, ...] = ()) -> Any:
    """``update`` merged over ``base`` (neither is modified).

    Mappings merge key by key, except a plugin section whose ``name`` changes, which
    is replaced; lists and scalars are replaced.
    """
    if not (isinstance(base, dict) and isinstance(update, dict)):
        return copy.deepcopy(update)
    if (
        _section_path(path) == path
        and "name" in update
        and update["name"] != base.get("name")
    ):
        return copy.deepcopy(update)
    merged = copy.deepcopy(base)
    for key, value in update.items():
        child = (*path, str(key))
        merged[key] = merge(base[key], value, child) if key in base else value
    return merged


def _ordered(overrides: Iterable[Override]) -> list[Override]:
    """Section ``name`` overrides first (stable), as Hydra applies group choices
    before values."""
    items = list(overrides)

    def switches_plugin(o: Override) -> bool:
        section = _section_path(o.path)
        return not o.delete and section is not None and o.path == (*section, "name")

    return [o for o in items if switches_plugin(o)] + [
        o for o in items if not switches_plugin(o)
    ]


def apply_overrides(tree: dict[str, Any], overrides: Iterable[Override]) -> dict:
    """Applies ``overrides`` to a config tree in place and returns it.

    Raises:
        OverrideError: A path runs through a value that is not a mapping or list, a
            list index is out of range, or a removed key does not exist; the message
            names the override.
    """
    switched: set[tuple[str, ...]] = set()  # sections emptied by a name change
    for override in _ordered(overrides):
        _apply(tree, override, switched)
    return tree


def _apply(
    tree: dict[str, Any], override: Override, switched: set[tuple[str, ...]]
) -> None:
    *parents, last = override.path
    node: Any = tree
    walked: list[str] = []
    for part in parents:
        walked.append(part)
        child = _get(node, part, override)
        if child is _MISSING:
            if override.delete:
                raise OverrideError(
                    f"{override.describe()}: there is no key {'.'.join(walked)!r} "
                    "to remove from."
                )
            child = {}
            _put(node, part, child, override)
        node = child
    section = _section_path(override.path)
    if override.delete:
        if _get(node, last, override) is _MISSING:
            if section in switched:  # a key of the plugin the section switched from
                return
            raise OverrideError(
                f"{override.describe()}: there is no key {override.key!r} to remove."
            )
        if isinstance(node, list):
            del node[int(last)]
        else:
            del node[last]
        return
    value = copy.deepcopy(override.value)
    if section is not None and override.path == (*section, "name"):
        current = _get(node, "name", override)
        if current != value:  # another plugin: its section starts empty
            node.clear()
            switched.add(section)
    _put(node, last, value, override)


def _get(node: Any, part: str, override: Override) -> Any:
    if isinstance(node, dict):
        return node.get(part, _MISSING)
    if isinstance(node, list):
        index = _index(part, node, override)
        return node[index] if index < len(node) else _MISSING
    raise OverrideError(
        f"{override.describe()}: {override.key!r} runs through a value that is "
        f"neither a mapping nor a list ({node!r})."
    )


def _put(node: Any, part: str, value: Any, override: Override) -> None:
    if isinstance(node, dict):
        node[part] = value
        return
    if isinstance(node, list):
        index = _index(part, node, override)
        if index == len(node):
            node.append(value)
        else:
            node[index] = value
        return
    raise OverrideError(
        f"{override.describe()}: {override.key!r} runs through a value that is "
        f"neither a mapping nor a list ({node!r})."
    )


def _index(part: str, node: list, override: Override) -> int:
    if not part.isdigit():
        raise OverrideError(
            f"{override.describe()}: {part!r} is not a list index of {override.key!r}."
        )
    index = int(part)
    if index > len(node):
        raise OverrideError(
            f"{override.describe()}: index {index} is out of range (the list has "
            f"{len(node)} entries; {len(node)} appends one)."
        )
    return index


def attribution(
    label: str, overrides: Sequence[Override]
) -> Callable[[tuple[str, ...], str], str]:
    """``source(loc, message)``: what caused an error at the config location ``loc``
    (a key path), for messages: the last of ``overrides`` that set that location (or
    a key above or below it, or a top-level key the message names), else ``label``
    (the config's file)."""

    def source(loc: tuple[str, ...], message: str) -> str:
        setter = last_setter(overrides, loc, message)
        return label if setter is None else setter.describe()

    return source


def last_setter(
    overrides: Sequence[Override], loc: tuple[str, ...], message: str = ""
) -> Override | None:
    """The last of ``overrides`` that set the config location ``loc`` (or a key above
    or below it; for an empty ``loc``, a top-level key ``message`` names), or None
    when the config's files set it."""
    for override in reversed(overrides):
        path = override.path
        n = min(len(path), len(loc))
        if loc and path[:n] == loc[:n]:
            return override
        if not loc and re.search(rf"\b{re.escape(path[0])}\b", message):
            return override
    return None
