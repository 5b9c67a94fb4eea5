"""The plugin registry: entry points, loading a plugin by its registered name, and the
parameter constraints a plugin declares.
"""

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
