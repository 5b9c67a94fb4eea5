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

import difflib
import hashlib
import json
from collections.abc import Mapping
from typing import Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

from lfbd.config._tree import (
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
        recheck: What a re-check re-simulates, a re-check being a constraint that
            names the run's own environment (the twin's scene in highway-env, say):
            every elite the run calls valid, plus this many of the others drawn
            uniformly (seeded by the run's seed), or ``"all"`` for every elite. The
            summary's figures then say how many elites were left unchecked, the
            disagreements found and a 95 % upper bound on the disagreement rate among
            the unchecked ones. Other constraints always re-simulate every elite.
        checkpoint: When to write resumable checkpoints, or None for never.
        callbacks: Plugins of the group ``lfbd.callbacks`` that watch the run
            (``[{name: tensorboard, log_dir: tb}]``); the progress bar, the metrics
            file and the ``checkpoint`` schedule are added by lfbd itself.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    #: Keys added after configs were first written: `to_dict()` leaves each out
    #: while it holds its default, so older configs keep their `identity` (and
    #: their checkpoints resume).
    ADDED_LATER: ClassVar[frozenset[str]] = frozenset(
        {"constraint_evaluator", "recheck"}
    )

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
    recheck: int | Literal["all"] = 2000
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

    @field_validator("recheck", mode="before")
    @classmethod
    def _all_or_a_count(cls, value: Any) -> Any:
        counts = isinstance(value, int) and not isinstance(value, bool) and value >= 0
        if value == "all" or counts:
            return value
        raise ValueError(
            "give 'all' or how many of the elites the run calls not valid to "
            "re-check besides the valid ones (a whole number, at least 0)"
        )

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
                f"({self.evaluations}); set initial_samples too, at most "
                f"{self.evaluations} (e.g. --set "
                f"initial_samples={max(1, self.evaluations // 10)})"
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
