"""Loading a config: a file (and its ``base:`` tree) or a dict, its overrides, the
validation into an [`ExperimentConfig`][lfbd.config.ExperimentConfig] and the checks of
its plugin sections, with one sentence naming the file, override, key or value at
fault."""

from __future__ import annotations

import copy
import difflib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    ValidationError,
)

from lfbd.config._cluster_address import refuse_a_cluster_chosen_by_a_file
from lfbd.config._overrides import (
    Override,
    OverrideError,
    apply_overrides,
    as_overrides,
    attribution,
)
from lfbd.config._plugin_sections import check_plugin_section
from lfbd.config._schema import (
    CheckpointSection,
    DemosSection,
    ExperimentConfig,
    PluginSection,
)
from lfbd.config._tree import (
    ConfigError,
    anchor_override,
    anchor_paths,
    config_path,
    load_config_tree,
)


def _describe_validation_error(
    error: ValidationError, source: Callable[[tuple[str, ...], str], str]
) -> str:
    # A misspelt key also makes the key it stood for "missing": name the misspelling.
    errors = sorted(error.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    loc = tuple(str(part) for part in first["loc"])
    location = ".".join(loc) or "config"
    if first["type"] == "extra_forbidden":
        sections = {"checkpoint": CheckpointSection, "demos": DemosSection}
        model: Any = sections.get(loc[0], ExperimentConfig)
        if len(loc) == 1:
            model = ExperimentConfig
        known = sorted(model.model_fields)
        close = difflib.get_close_matches(loc[-1], known, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        return f"{source(loc, '')}: unknown config key {location!r}.{hint}"
    if first["type"] == "missing":
        return f"{source(loc, '')}: required config key {location!r} is missing."
    value = first.get("input")
    message = first["msg"].removeprefix("Value error, ")
    if first["type"].startswith("value_error") or location == "config":
        return f"{source(loc, message)}: {message}."
    return f"{source(loc, message)}: config key {location!r} = {value!r}: {message}."


def _plugin_sections(
    experiment: ExperimentConfig,
) -> list[tuple[str, PluginSection, tuple[str, ...]]]:
    """``(group, section, where in the config)`` of every plugin the config names."""
    sections: list[tuple[str, PluginSection, tuple[str, ...]]] = [
        ("environments", experiment.environment, ("environment",)),
        ("encoders", experiment.encoder, ("encoder",)),
        ("archives", experiment.archive, ("archive",)),
        *(
            ("emitters", emitter, ("emitters", str(i)))
            for i, emitter in enumerate(experiment.emitters)
        ),
        ("evaluators", experiment.evaluator, ("evaluator",)),
        *(
            ("callbacks", callback, ("callbacks", str(i)))
            for i, callback in enumerate(experiment.callbacks)
        ),
        *(
            ("environments", constraint, ("constraints", str(i)))
            for i, constraint in enumerate(experiment.constraints)
        ),
    ]
    if experiment.constraint_evaluator is not None:
        where = ("constraint_evaluator",)
        sections.append(("evaluators", experiment.constraint_evaluator, where))
    if experiment.demos is not None and experiment.demos.environment is not None:
        sections.append(
            ("environments", experiment.demos.environment, ("demos", "environment"))
        )
    return sections


def load_config(
    source: str | Path | Mapping[str, Any],
    overrides: Mapping[str, Any] | Sequence[str | Override] | None = None,
    *,
    seed: int | None = None,
    allow_import_targets: bool = False,
    cluster_from_file: Literal["refuse", "local"] = "refuse",
) -> ExperimentConfig:
    """Loads, merges, overrides and validates an experiment config.

    Plugin sections follow config-group semantics ([`lfbd.config`][lfbd.config]):
    a section whose ``name`` changes starts empty.

    Args:
        source: A YAML path, a short experiment name (``planning-multimodal``) or a
            dict.
        overrides: ``["key.sub=value", "~key", ...]``, ``{"key.sub": value}`` or
            [`Override`][lfbd.config.Override] objects (which name their source, such
            as ``--set key=value``, in messages).
        seed: Replaces the config's ``seed``.
        allow_import_targets: Let plugin sections name ``"package.module:Attr"``
            import targets besides registered plugins (configs you wrote yourself
            only: importing runs the module's code).
        cluster_from_file: What to do when a file, not the user, names the Ray
            cluster to join: refuse (`ClusterChoiceError`), or use the local
            evaluator instead.

    Raises:
        ConfigError: One sentence naming the file, override, key or value at fault.
    """
    # Relative file paths resolve where they were written: a file's from its folder
    # (as it is read), a dict's and the overrides' from the working directory. The
    # resolved config names files, not places relative to wherever it is read next.
    if isinstance(source, Mapping):
        label = "config"
        tree = anchor_paths(copy.deepcopy(dict(source)), Path.cwd())
    else:
        path = config_path(source)
        label = str(path)
        tree = load_config_tree(path)
    try:
        applied = [anchor_override(o, Path.cwd()) for o in as_overrides(overrides)]
        if seed is not None:
            applied.append(Override("seed", int(seed), source=f"seed {seed}"))
        apply_overrides(tree, applied)
    except OverrideError as error:
        raise ConfigError(str(error)) from error
    source_of = attribution(label, applied)
    try:
        experiment = ExperimentConfig.model_validate(tree)
    except ValidationError as error:
        raise ConfigError(_describe_validation_error(error, source_of)) from error
    if not isinstance(source, Mapping):
        experiment = refuse_a_cluster_chosen_by_a_file(
            experiment, label, applied, cluster_from_file
        )
    sections = _plugin_sections(experiment)
    for kind, section, where in sections:
        try:
            check_plugin_section(
                kind,
                section,
                ".".join(where),
                allow_import_targets=allow_import_targets,
            )
        except ConfigError as error:
            loc = (*where, *error.key)
            culprit = source_of(loc, str(error))
            if culprit == label and not isinstance(source, Mapping):
                raise ConfigError(f"{label}: {error}") from error.__cause__
            if culprit != label:
                raise ConfigError(f"{culprit}: {error}") from error.__cause__
            raise
    return experiment
