"""Building environments from a spec (registry name + keyword arguments)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lfbd.envs._base import Environment
from lfbd.registry import _plugins as plugins


@dataclass(frozen=True)
class EnvironmentSpec:
    """What is needed to rebuild an environment anywhere: a name and its kwargs.

    Attributes:
        name: Registry name (group ``lfbd.environments``) or ``"module:Class"``.
        kwargs: Keyword arguments of the environment's constructor.
    """

    name: str
    kwargs: dict[str, Any] = field(default_factory=dict)

    def make(self) -> Environment:
        """Builds a fresh environment from this spec."""
        return make(self.name, **self.kwargs)


def make(name: str, **kwargs: Any) -> Environment:
    """Builds the environment registered as ``name`` (like ``gymnasium.make``).

    Raises:
        lfbd.registry.PluginError: ``name`` is unknown or fails to import.
        TypeError: The object registered is not an
            [`Environment`][lfbd.envs.Environment].
    """
    factory = plugins.load("environments", name)
    env = factory(**kwargs)
    if not isinstance(env, Environment):
        raise TypeError(
            f"Environment {name!r} built a {type(env).__name__}, which is not an "
            "lfbd.envs.Environment."
        )
    return env
