"""A config's plugin sections checked against the installed plugins: the name is a
registered plugin (or an import target the user allowed), its requirements are
installed, and its keyword arguments fit the plugin's declared parameters
([`lfbd.registry.check_kwargs()`][lfbd.registry.check_kwargs])."""

from __future__ import annotations

from typing import Any, Protocol

from lfbd.config._tree import ConfigError
from lfbd.registry import _plugins as plugins


class PluginSection(Protocol):
    """What is checked of a config's plugin section
    ([`lfbd.config._schema.PluginSection`][lfbd.config._schema.PluginSection])."""

    @property
    def name(self) -> str: ...

    @property
    def kwargs(self) -> dict[str, Any]: ...


def check_plugin_section(
    kind: str,
    section: PluginSection,
    where: str,
    *,
    allow_import_targets: bool = False,
) -> Any:
    """Loads the plugin of ``section`` and checks its keyword arguments.

    Args:
        kind: The plugin kind (``"encoders"``, ...).
        section: The config section.
        where: Its place in the config, for messages (``"encoder"``).
        allow_import_targets: Accept a ``"package.module:Attr"`` name that is not a
            registered plugin, and import paths in forwarded values (files you wrote).

    Returns:
        The loaded plugin object (class or factory).

    Raises:
        ConfigError: Unknown plugin name, an import target or path without the
            opt-in, unknown, mistyped or missing keyword argument.
    """
    if (
        ":" in section.name
        and not allow_import_targets
        and section.name not in plugins.available(kind)
    ):
        raise ConfigError(
            f"{where}.name = {section.name!r} is an import target, not a registered "
            f"{kind[:-1]} name: a config may name only registered plugins (see `lfbd "
            "plugins`). For a config you wrote yourself, pass --allow-import-targets "
            "(allow_import_targets=True in Python).",
            key=("name",),
        )
    try:
        obj = plugins.load(kind, section.name)
    except plugins.PluginError as error:
        raise ConfigError(f"{where}.name: {error}", key=("name",)) from error
    missing = ", ".join(plugins.missing_requirements(kind, section.name))
    if missing:
        message = (
            f"{where}.name: {kind[:-1]} {section.name!r} needs {missing}, which is "
            "not installed."
        )
        cause = plugins.PluginNotFoundError(message)
        raise ConfigError(message, key=("name",)) from cause
    try:
        plugins.check_kwargs(
            kind,
            section.name,
            obj,
            section.kwargs,
            where=where,
            allow_import_targets=allow_import_targets,
        )
    except plugins.PluginParameterError as error:
        raise ConfigError(str(error), key=error.key) from error
    return obj
