"""Experiment configs: YAML files merged and overridden
([`lfbd.config`][lfbd.config]), validated into typed pydantic models, plugin
sections checked against each plugin's own parameters.

A config looks like:

```yaml
name: planning-multimodal
seed: 0
evaluations: 100000        # total budget, initial samples included
initial_samples: 10000
batch_size: 1000
environment: {name: planning, demos: multimodal}
encoder: {name: gmm-topm, n_components: 20, m: 6}
archive: {name: hashed}
emitters: [{name: gaussian, sigma: 0.5}]
evaluator: {name: local}
```

Every plugin section is ``{name: <registry name>, **kwargs}``. A file may start from
another with ``base: other.yaml`` (a path relative to the file, or a shipped
experiment's name); its keys are merged over the base's. Overrides are dotted keys,
``encoder.m=4`` or ``emitters.0.sigma=0.3``, with YAML values, ``~encoder.m`` to
remove a key. A plugin section whose ``name`` changes starts empty, as a config group
does in Hydra (see [`lfbd.config`][lfbd.config]).

Files are read into plain trees by [`lfbd.config`][lfbd.config].
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from lfbd.config._cluster_address import (
    refuse_a_cluster_chosen_by_a_file,
)
from lfbd.config._overrides import (
    Override,
    OverrideError,
    apply_overrides,
    as_overrides,
    attribution,
)
from lfbd.config._plugin_sections import check_plugin_section
from lfbd.config._tree import (
    ConfigError,
    anchor_override,
    anchor_paths,
    config_path,
    experiment_names,
    load_config_tree,
)
from lfbd.registry import _plugins as plugins

#: Longest run or sweep name, in UTF-8 bytes: a folder name holds 255 on common file
#: systems, and lfbd adds suffixes (``-2``, ``-seed3``, temporary names).
MAX_NAME_BYTES = 200


def check_folder_name(name: str, what: str) -> None:
    """Refuses a name that is not one plain folder name (it becomes a folder under
    ``runs/`` or ``ablations/``, and must not point anywhere else).

    Raises:
        ValueError: A separator, ``..``, a leading dot, a control character, or
            more than `MAX_NAME_BYTES` bytes.
    """
    size = len(name.encode("utf-8", "surrogatepass"))
    if size > MAX_NAME_BYTES:
        raise ValueError(
            f"{what} {name[:40]!r}... is {size} bytes long; a name is at most "
            f"{MAX_NAME_BYTES} bytes (it names a folder, and file systems hold 255)"
        )
    if (
        "/" in name
        or "\\" in name
        or name.startswith(".")
        or any(ord(c) < 32 for c in name)
    ):
        raise ValueError(
            f"{what} {name!r} must be a plain folder name (no '/', '\\', leading "
            "'.' or '..'): it names the output folder"
        )


class PluginSection(BaseModel):
    """``{name: <registry name>, **kwargs}`` for one plugin."""

    model_config = ConfigDict(extra="allow", frozen=True)

    name: str = Field(min_length=1)

    @property
    def kwargs(self) -> dict[str, Any]:
        """The plugin's keyword arguments (every key but ``name``)."""
        return dict(self.model_extra or {})


def environment_section(spec: str | Mapping[str, Any] | PluginSection) -> PluginSection:
    """The environment section a spec names: ``{name: ..., **kwargs}`` as it is, a
    registered environment's name, or an experiment's name (its ``environment``
    section, so ``franka-multimodal`` means the environment that experiment runs).

    Raises:
        ValueError: A name that is neither a registered environment nor a known
            experiment, or a mapping without ``name``.
    """
    if isinstance(spec, PluginSection):
        return spec
    if isinstance(spec, Mapping):
        if "name" not in spec:
            raise ValueError(f"{dict(spec)!r} names no environment ('name' is missing)")
        return PluginSection(**{str(k): v for k, v in spec.items()})
    if not isinstance(spec, str) or not spec:
        raise ValueError(
            "an environment is a registry name, an experiment name or a mapping "
            f"{{name: ..., ...}}, not a {type(spec).__name__} ({spec!r})"
        )
    if spec in plugins.available("environments"):
        return PluginSection(name=spec)
    names = experiment_names()
    if spec in names:
        section = load_config_tree(names[spec]).get("environment")
        if not isinstance(section, Mapping) or "name" not in section:
            raise ValueError(f"experiment {spec!r} has no environment section")
        return PluginSection(**section)
    known = sorted(plugins.available("environments"))
    close = difflib.get_close_matches(spec, [*known, *names], n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ValueError(
        f"{spec!r} is neither a registered environment ({', '.join(known)}) nor a "
        f"known experiment{hint}"
    )


class DemosSection(BaseModel):
    """Where the demonstrations come from instead of the environment's own
    [`demos()`][lfbd.envs.Environment.demos]: exactly one of

    - ``path``: the user's own file (see `lfbd.store.load_demos()`
      for the formats);
    - ``environment``: another environment's demonstrations, as for
      `environment_section()` (the Franka arm's for the planning toy laid out in
      the arm's workspace, App. A.6). Its states must have the run's state
      dimension.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    path: str | None = Field(default=None, min_length=1)
    environment: PluginSection | None = None

    @field_validator("environment", mode="before")
    @classmethod
    def _name_alone(cls, value: Any) -> Any:
        if not isinstance(value, str):
            return value
        try:
            return environment_section(value)
        except ValueError as error:
            raise ValueError(f"demos.environment: {error}") from None

    @model_validator(mode="after")
    def _exactly_one(self) -> DemosSection:
        if (self.path is None) == (self.environment is None):
            raise ValueError(
                "demos takes exactly one of 'path' (a file) and 'environment' "
                "(another environment's demonstrations)"
            )
        return self


class CheckpointSection(BaseModel):
    """``checkpoint: {every_iterations: N, every_seconds: T, keep: K}``.

    A checkpoint is written after every ``every_iterations`` batches and/or when
    ``every_seconds`` have passed since the last one; the newest ``keep`` are kept.
    A run that completes removes its checkpoints unless ``keep_after_completion``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    every_iterations: int | None = Field(default=None, gt=0)
    every_seconds: float | None = Field(default=None, gt=0)
    keep: int = Field(default=2, ge=1)
    keep_after_completion: bool = False


class ExperimentConfig(BaseModel):
    """A fully resolved experiment.

    Attributes:
        name: Run name (also the default output folder ``runs/<name>``).
        seed: Master seed; every random stream of the run derives from it.
        evaluations: Total evaluation budget, initial samples included. The run
            stops at the first batch boundary at or past it.
        initial_samples: Uniformly sampled policies evaluated first (Alg. 2).
        batch_size: Policies evaluated per iteration, split evenly among emitters.
        environment, encoder, archive: Plugin sections.
        emitters: One or more emitter sections.
        evaluator: Where rollouts run: ``local`` (in-process, the default) or
            ``ray`` (actors; ``workers``, ``address``, ``chunk_size``, ...).
        plots: Whether to write PNG plots into the run folder.
        analysis: Whether to add the coverage / modes analysis
            ([`lfbd.views.analyse()`][lfbd.views.analyse]) to the summary.
        demos: The user's own demonstrations (or another environment's), or None
            for the environment's.
        constraints: Environments every elite is re-simulated in once the search
            is done (the post-hoc constraint search, on the run's evaluator), each a
            registered name, an experiment's name (its environment) or ``{name:
            ..., **kwargs}``; the summary's ``constraints`` gives, per environment,
            how many elites are valid there (App. A.6: trained on the planning toy,
            checked on the Franka arm). A constraint naming the run's own
            environment starts from the run's environment section, its own keys
            replacing those: ``{name: highway, simulator: highway-env}`` is the
            run's scene, simulated by highway-env.
        constraint_evaluator: Where the constraint checks' rollouts run, or None
            for the search's evaluator: ``{name: ray, workers: 2}`` re-checks the
            elites of a local run on two actors.
        checkpoint: When to write resumable checkpoints, or None for never.
        callbacks: Plugins of the group ``lfbd.callbacks`` that watch the run
            (``[{name: tensorboard, log_dir: tb}]``); the progress bar, the metrics
            file and the ``checkpoint`` schedule are added by lfbd itself.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    #: Keys added after configs were first written: `to_dict()` leaves each out
    #: while it holds its default, so older configs keep their `identity` (and
    #: their checkpoints resume).
    ADDED_LATER: ClassVar[frozenset[str]] = frozenset({"constraint_evaluator"})

    name: str = Field(min_length=1)
    seed: int = Field(default=0, ge=0)
    evaluations: int = Field(gt=0)
    initial_samples: int = Field(ge=0)
    batch_size: int = Field(gt=0)
    environment: PluginSection
    encoder: PluginSection
    archive: PluginSection = PluginSection(name="hashed")
    emitters: list[PluginSection] = Field(min_length=1)
    evaluator: PluginSection = PluginSection(name="local")
    plots: bool = True
    analysis: bool = True
    demos: DemosSection | None = None
    constraints: list[PluginSection] = Field(default_factory=list)
    constraint_evaluator: PluginSection | None = None
    checkpoint: CheckpointSection | None = None
    callbacks: list[PluginSection] = Field(default_factory=list)

    @field_validator("constraints", mode="before")
    @classmethod
    def _constraint_sections(cls, value: Any) -> Any:
        if not isinstance(value, list):
            return value
        sections = []
        for i, spec in enumerate(value):
            try:
                sections.append(environment_section(spec))
            except ValueError as error:
                raise ValueError(f"constraints.{i}: {error}") from None
        return sections

    @field_validator("name")
    @classmethod
    def _name_is_a_folder_name(cls, name: str) -> str:
        check_folder_name(name, "name")
        return name

    @model_validator(mode="after")
    def _constraints_start_from_the_environment(self) -> ExperimentConfig:
        own = self.environment
        layered = [
            PluginSection(**{**own.kwargs, **c.kwargs, "name": c.name})
            if c.name == own.name
            else c
            for c in self.constraints
        ]
        if layered == self.constraints:
            return self
        return self.model_copy(update={"constraints": layered})

    @model_validator(mode="after")
    def _check_budget(self) -> ExperimentConfig:
        if self.initial_samples > self.evaluations:
            raise ValueError(
                f"initial_samples ({self.initial_samples}) exceeds evaluations "
                f"({self.evaluations})"
            )
        if self.batch_size < len(self.emitters):
            raise ValueError(
                f"batch_size ({self.batch_size}) is smaller than the number of "
                f"emitters ({len(self.emitters)})"
            )
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (plugin kwargs inlined), as written to ``config.yaml``;
        without the `ADDED_LATER` keys that hold their default."""
        fields = type(self).model_fields
        at_default = {
            key for key in self.ADDED_LATER if getattr(self, key) == fields[key].default
        }
        return self.model_dump(mode="json", exclude=at_default)

    @property
    def identity(self) -> str:
        """SHA-256 of the resolved config (key order does not matter): what ties a
        checkpoint to the run it belongs to."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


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
