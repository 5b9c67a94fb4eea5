"""The conformance checks of an installed plugin, by its group and registry name:
what ``lfbd plugins check NAME`` runs."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

from lfbd.envs import EnvironmentSpec
from lfbd.registry import _plugins as plugins
from lfbd.testing._base import Check
from lfbd.testing.archives import archive_factory_checks
from lfbd.testing.callbacks import callback_checks
from lfbd.testing.emitters import emitter_factory_checks
from lfbd.testing.encoders import encoder_checks
from lfbd.testing.environments import environment_checks
from lfbd.testing.evaluators import evaluator_checks

#: The groups whose plugins have conformance checks (commands have none).
CHECKED_GROUPS = (
    "environments",
    "encoders",
    "archives",
    "emitters",
    "evaluators",
    "callbacks",
)


def plugin_checks(
    group: str, name: str, params: Mapping[str, Any] | None = None
) -> list[Check]:
    """The checks of the plugin ``name`` of ``group``, built as a config section
    ``{name: NAME, **params}`` builds it (an encoder is fitted on the ``planning``
    demonstrations).

    Raises:
        ValueError: ``group`` has no checks.
        lfbd.registry.PluginError: ``name`` is not a plugin of ``group``.
    """
    if group not in CHECKED_GROUPS:
        raise ValueError(
            f"plugins of the group {group!r} have no conformance checks; the groups "
            f"that have: {', '.join(CHECKED_GROUPS)}."
        )
    target = plugins.load(group, name)
    kwargs = dict(params or {})
    if group == "environments":
        return environment_checks(EnvironmentSpec(name, kwargs))
    if group == "encoders":
        return encoder_checks(target(**kwargs), name=name)
    if group == "archives":
        return archive_factory_checks(functools.partial(target, **kwargs), label=name)
    if group == "emitters":
        return emitter_factory_checks(functools.partial(target, **kwargs), label=name)
    if group == "evaluators":
        return evaluator_checks(target, **kwargs)
    return callback_checks(functools.partial(target, **kwargs), label=name)
