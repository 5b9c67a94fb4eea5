"""The plugin registry: entry points, loading a plugin by its registered name, and the
parameter constraints a plugin declares.
"""

from typing import TYPE_CHECKING

from lfbd.utils._lazy import lazy_attributes

if TYPE_CHECKING:
    from lfbd.registry._constraints import (
        Forwarded,
        NonNegativeFinite,
        NonNegativeInt,
        PositiveFinite,
        PositiveInt,
        StrictBool,
    )
    from lfbd.registry._plugins import (
        GROUPS,
        SUPPLIED_BY_LFBD,
        PluginError,
        PluginInfo,
        PluginNotFoundError,
        PluginParameterError,
        available,
        check_kwargs,
        check_parameters,
        describe,
        load,
        missing_requirements,
        plugin_parameters,
        register,
        unregister,
        validated,
    )

__all__ = [
    "GROUPS",
    "SUPPLIED_BY_LFBD",
    "Forwarded",
    "NonNegativeFinite",
    "NonNegativeInt",
    "PluginError",
    "PluginInfo",
    "PluginNotFoundError",
    "PluginParameterError",
    "PositiveFinite",
    "PositiveInt",
    "StrictBool",
    "available",
    "check_kwargs",
    "check_parameters",
    "describe",
    "load",
    "missing_requirements",
    "plugin_parameters",
    "register",
    "unregister",
    "validated",
]

__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "Forwarded": "_constraints",
        "NonNegativeFinite": "_constraints",
        "NonNegativeInt": "_constraints",
        "PositiveFinite": "_constraints",
        "PositiveInt": "_constraints",
        "StrictBool": "_constraints",
        "GROUPS": "_plugins",
        "SUPPLIED_BY_LFBD": "_plugins",
        "PluginError": "_plugins",
        "PluginInfo": "_plugins",
        "PluginNotFoundError": "_plugins",
        "PluginParameterError": "_plugins",
        "available": "_plugins",
        "check_kwargs": "_plugins",
        "check_parameters": "_plugins",
        "describe": "_plugins",
        "load": "_plugins",
        "missing_requirements": "_plugins",
        "plugin_parameters": "_plugins",
        "register": "_plugins",
        "unregister": "_plugins",
        "validated": "_plugins",
    },
)
