"""Plugin registry over Python entry points.

Every name a user can write in a config (an environment, an encoder, an archive, an
emitter, an evaluator) is looked up here. Built-ins and third-party plugins are found
the same way: through the entry-point groups ``lfbd.environments``, ``lfbd.encoders``,
``lfbd.archives``, ``lfbd.emitters`` and ``lfbd.evaluators``. The core registers its
own built-ins in its ``pyproject.toml``.

Example:

```python
from lfbd.registry import _plugins as plugins
plugins.available("encoders")            # {"gmm-topm": "lfbd 0.1.0", ...}
Encoder = plugins.load("encoders", "gmm-topm")
Encoder = plugins.load("encoders", "my_pkg.encoders:MyEncoder")  # explicit path
plugins.register("encoders", "mine", MyEncoder)  # tests and notebooks
```

Loading is lazy: only the plugin asked for is imported.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata as metadata
import inspect
import typing
from dataclasses import dataclass
from typing import Any

from lfbd.errors import LfbdError
from lfbd.registry._entry_points import distribution_label, installed_entry_points

#: Short kind name -> entry-point group.
GROUPS: dict[str, str] = {
    "environments": "lfbd.environments",
    "encoders": "lfbd.encoders",
    "archives": "lfbd.archives",
    "emitters": "lfbd.emitters",
    "evaluators": "lfbd.evaluators",
    "callbacks": "lfbd.callbacks",
    "commands": "lfbd.commands",
}

#: The contract of each group: keyword arguments the run loop itself passes to a
#: plugin (so a config may not set them). Environments and encoders get only their
#: config keys; archives, emitters and evaluators also get these.
SUPPLIED_BY_LFBD: dict[str, frozenset[str]] = {
    "environments": frozenset(),
    "encoders": frozenset(),
    "archives": frozenset(
        {"solution_dim", "measure_space", "extra_fields", "qd_score_offset", "seed"}
    ),
    "emitters": frozenset({"archive", "bounds", "batch_size", "seed"}),
    "evaluators": frozenset({"spec"}),
    "callbacks": frozenset(),
    "commands": frozenset(),
}

# Plugins registered at run time with `register`, by kind then name.
_REGISTERED: dict[str, dict[str, Any]] = {kind: {} for kind in GROUPS}


class PluginError(LfbdError, LookupError):
    """A plugin could not be found or loaded; the message says which and why."""


class PluginNotFoundError(PluginError):
    """No plugin of that name is installed, or its module fails to import: the
    plugin is not usable on this machine (``lfbd ablate`` skips such cells)."""


@dataclass(frozen=True)
class PluginInfo:
    """Where a plugin name comes from.

    Attributes:
        kind: One of `GROUPS`' keys, e.g. ``"encoders"``.
        name: The registry name, e.g. ``"gmm-topm"``.
        target: ``"module:attribute"`` the name resolves to.
        distribution: ``"name version"`` of the distribution providing it, or
            ``"<registered>"`` for [`register()`][lfbd.registry.register].
    """

    kind: str
    name: str
    target: str
    distribution: str


def _check_kind(kind: str) -> str:
    if kind not in GROUPS:
        raise PluginError(
            f"Unknown plugin kind {kind!r}; expected one of {sorted(GROUPS)}."
        )
    return GROUPS[kind]


def _entry_points(kind: str) -> dict[str, list[metadata.EntryPoint]]:
    """All entry points of a kind by name (a name may have several providers)."""
    group = _check_kind(kind)
    found: dict[str, list[metadata.EntryPoint]] = {}
    seen: set[tuple[str, str, str]] = set()
    for ep in installed_entry_points(group):
        dist = distribution_label(ep)
        # The same distribution can be visible twice on sys.path (e.g. an editable
        # install plus a source checkout); that is one provider, not a conflict.
        key = (ep.name, ep.value, dist)
        if key in seen:
            continue
        seen.add(key)
        found.setdefault(ep.name, []).append(ep)
    return found


def _unique_entry_point(kind: str, name: str, eps: list[metadata.EntryPoint]):
    providers = {distribution_label(ep) for ep in eps}
    if len(providers) > 1:
        raise PluginError(
            f"The {kind[:-1]} name {name!r} is provided by more than one "
            f"distribution: {', '.join(sorted(providers))}; uninstall one of them "
            "or name the class explicitly as 'package.module:Class'."
        )
    return eps[0]


def describe(kind: str) -> list[PluginInfo]:
    """Every name of a kind with its target and providing distribution, sorted.

    Nothing is imported. A name provided by two distributions is listed twice.
    """
    infos = [
        PluginInfo(kind, name, ep.value, distribution_label(ep))
        for name, eps in _entry_points(kind).items()
        for ep in eps
    ]
    for name, obj in _REGISTERED[kind].items():
        target = (
            f"{getattr(obj, '__module__', '?')}:{getattr(obj, '__qualname__', obj)}"
        )
        infos.append(PluginInfo(kind, name, target, "<registered>"))
    return sorted(infos, key=lambda info: (info.name, info.distribution))


def available(kind: str) -> dict[str, str]:
    """Names of a kind mapped to their providing distribution (nothing imported)."""
    return {info.name: info.distribution for info in describe(kind)}


def _load_target(target: str, what: str) -> Any:
    module_name, _, attribute = target.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attribute.split("."):
            obj = getattr(obj, part)
    except Exception as error:  # any import-time failure of a plugin is reported
        raise PluginNotFoundError(
            f"Could not load {what} ({target!r}): {type(error).__name__}: {error}"
        ) from error
    return obj


def load(kind: str, name: str) -> Any:
    """Returns the object (class or factory) registered as ``name`` for ``kind``.

    Args:
        kind: ``"environments"``, ``"encoders"``, ``"archives"`` or ``"emitters"``.
        name: A registry name, or an explicit ``"package.module:Attribute"`` path.

    Raises:
        PluginError: The name is unknown (the message lists the available names), is
            provided by two distributions, or its module fails to import (the message
            names the entry point and the import error).
    """
    _check_kind(kind)
    if name in _REGISTERED[kind]:
        return _REGISTERED[kind][name]
    eps = _entry_points(kind)
    if name in eps:
        ep = _unique_entry_point(kind, name, eps[name])
        return _load_target(
            f"{ep.module}:{ep.attr}",
            f"{kind[:-1]} {name!r} from entry point {ep.group}:{ep.name}",
        )
    if ":" in name:
        return _load_target(name, f"{kind[:-1]} {name!r}")
    names = sorted(set(eps) | set(_REGISTERED[kind]))
    close = difflib.get_close_matches(name, names, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise PluginNotFoundError(
        f"Unknown {kind[:-1]} {name!r}.{hint} Available: {', '.join(names) or 'none'}"
        " (or give an explicit 'package.module:Class')."
    )


def missing_requirements(kind: str, name: str) -> list[str]:
    """What an entry-point plugin needs but is not installed, as
    ``"requirement (install command)"``; nothing is imported.

    Read from the packaging metadata: the requirements of the distribution that
    provides the entry point, and of the extras its entry point names (the core's
    ``ray = "lfbd.evaluators._ray:RayEvaluator [ray]"`` needs ``lfbd[ray]``).
    Plugins registered with [`register()`][lfbd.registry.register] have no metadata: an
    empty list.
    """
    eps = _entry_points(kind).get(name)
    if not eps or name in _REGISTERED[kind]:
        return []
    ep = eps[0]
    dist = getattr(ep, "dist", None)
    if dist is None:
        return []
    from packaging.requirements import InvalidRequirement, Requirement

    wanted = set(ep.extras)
    missing = []
    for text in dist.requires or []:
        try:
            requirement = Requirement(text)
        except InvalidRequirement:
            continue
        marker = requirement.marker
        if marker is None:
            needed, extras = True, set()
        else:
            needed = marker.evaluate({"extra": ""})
            extras = {extra for extra in wanted if marker.evaluate({"extra": extra})}
        if not (needed or extras) or _installed(requirement.name):
            continue
        label = dist.metadata["Name"]
        hint = (
            f"pip install '{label}[{sorted(extras)[0]}]'"
            if extras and not needed
            else f"pip install '{requirement}'"
        )
        missing.append(f"{requirement.name} ({hint})")
    return missing


def _installed(distribution: str) -> bool:
    """Whether a distribution of that name is installed."""
    try:
        metadata.distribution(distribution)
    except metadata.PackageNotFoundError:
        return False
    return True


def register(kind: str, name: str, obj: Any, *, overwrite: bool = False) -> None:
    """Registers ``obj`` under ``name`` for this process (tests, notebooks).

    Raises:
        PluginError: ``name`` is already registered or provided by an entry point and
            ``overwrite`` is False.
    """
    _check_kind(kind)
    if not overwrite and (name in _REGISTERED[kind] or name in _entry_points(kind)):
        raise PluginError(
            f"The {kind[:-1]} name {name!r} is already taken; pass overwrite=True "
            "to replace it."
        )
    _REGISTERED[kind][name] = obj


def unregister(kind: str, name: str) -> None:
    """Removes a name added with [`register()`][lfbd.registry.register] (no-op if
    absent)."""
    _check_kind(kind)
    _REGISTERED[kind].pop(name, None)


# -- the parameters of a plugin --------------------------------------------------------


class PluginParameterError(LfbdError, ValueError):
    """A plugin's keyword arguments do not fit its signature; ``key`` names the
    argument at fault (empty for a missing one)."""

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key: tuple[str, ...] = (key,) if key else ()


def plugin_parameters(obj: Any) -> tuple[set[str], set[str], bool]:
    """Keyword parameters of a plugin class or factory.

    Follows ``**kwargs`` up the class hierarchy, so a subclass that forwards its
    keyword arguments accepts its parents' parameters.

    Returns:
        ``(accepted, required, open_ended)``: accepted names, names without a
        default, and whether arbitrary keywords are accepted.
    """
    if inspect.isclass(obj):
        targets = [
            vars(cls)["__init__"]
            for cls in obj.__mro__
            if "__init__" in vars(cls) and cls is not object
        ]
    else:
        targets = [obj]
    accepted: set[str] = set()
    required: set[str] = set()
    for target in targets:
        try:
            params = list(inspect.signature(target).parameters.values())
        except (TypeError, ValueError):
            return accepted, required, True
        forwards = False
        for p in params:
            if p.name == "self" or p.kind is p.VAR_POSITIONAL:
                continue
            if p.kind is p.VAR_KEYWORD:
                forwards = True
            elif p.name not in accepted:  # a subclass's own default wins
                accepted.add(p.name)
                if p.default is p.empty:
                    required.add(p.name)
        if not forwards:
            return accepted, required, False
    return accepted, required, True


def check_kwargs(
    kind: str,
    name: str,
    obj: Any,
    kwargs: dict[str, Any],
    *,
    where: str,
    allow_import_targets: bool = False,
) -> None:
    """Checks the keyword arguments a config gives plugin ``obj`` (``name`` of
    ``kind``): by name against its signature (following ``**kwargs`` up the class
    hierarchy), by type against its annotations (pydantic), that none is one
    lfbd passes itself (`SUPPLIED_BY_LFBD`) and none required is missing, and that
    no value the plugin forwards to a third party
    (`lfbd.registry.Forwarded`) names an import
    path, unless ``allow_import_targets``.

    Raises:
        PluginParameterError: One sentence naming ``where.key``.
    """
    accepted, required, open_ended = plugin_parameters(obj)
    supplied = SUPPLIED_BY_LFBD[kind]
    user_accepted = accepted - supplied
    for key in kwargs:
        if key in supplied:
            raise PluginParameterError(
                f"{where}.{key} is set by lfbd itself and cannot be configured.", key
            )
        if not open_ended and key not in accepted:
            close = difflib.get_close_matches(key, sorted(user_accepted), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise PluginParameterError(
                f"{where}.{key} is not a parameter of {kind[:-1]} {name!r}."
                f"{hint} Its parameters: {', '.join(sorted(user_accepted)) or 'none'}.",
                key,
            )
    hints = _type_hints(obj)
    for key, value in kwargs.items():
        if key in hints:
            _check_type(hints[key], value, f"{where}.{key}", key)
            if not allow_import_targets:
                _refuse_import_paths(hints[key], value, f"{where}.{key}", key)
    missing = sorted(required - supplied - set(kwargs))
    if missing:
        raise PluginParameterError(
            f"{where} is missing required parameter(s) {', '.join(missing)} of "
            f"{kind[:-1]} {name!r}."
        )


def _refuse_import_paths(annotation: Any, value: Any, where: str, key: str) -> None:
    """Refuses a forwarded value holding a string that a third party could import."""
    from lfbd.registry._constraints import import_paths, is_forwarded

    if not is_forwarded(annotation):
        return
    paths = import_paths(value, where)
    if paths:
        location, path = paths[0]
        raise PluginParameterError(
            f"{location} = {path!r} names a module, class or function, and this value "
            "is handed to third-party code that may import it: a config never makes "
            "lfbd import code. For a config you wrote yourself, pass "
            "--allow-import-targets (allow_import_targets=True in Python).",
            key,
        )


def _type_hints(obj: Any) -> dict[str, Any]:
    """Resolved parameter annotations of a plugin class (``__init__``) or factory."""
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        return typing.get_type_hints(target, include_extras=True)
    except Exception:  # unresolvable annotations: leave the checks to the plugin
        return {}


def _check_type(annotation: Any, value: Any, where: str, key: str) -> None:
    """Raises PluginParameterError when ``value`` does not fit ``annotation``
    (pydantic, lax)."""
    from pydantic import TypeAdapter

    try:
        adapter = TypeAdapter(annotation)
    except Exception:  # a type pydantic cannot validate (e.g. an ndarray)
        return
    validated(adapter, value, where, key)


def validated(adapter: Any, value: Any, where: str, key: str | None = None) -> Any:
    """``value`` validated by the pydantic ``TypeAdapter`` ``adapter``, or a
    [`PluginParameterError`][lfbd.registry.PluginParameterError] of one sentence naming
    ``where`` and, inside a
    nested value, the failing entry (``where = {...}: hidden.0: ...``)."""
    from pydantic import ValidationError

    try:
        return adapter.validate_python(value)
    except ValidationError as error:
        errors = error.errors(include_url=False)
        first = errors[0]
        inner = ".".join(str(part) for part in first["loc"])
        message = first["msg"]
        if len(errors) > 1 and all(_union_member(e["loc"]) for e in errors):
            inner, message = "", "; or ".join(e["msg"] for e in errors)
        within = f"{inner}: " if inner else ""
        raise PluginParameterError(
            f"{where} = {value!r}: {within}{message}.", key
        ) from error


def _union_member(loc: tuple[Any, ...]) -> bool:
    """Whether a pydantic error location names only a member of a union (``int``,
    ``literal['auto']``): each member's error is then one alternative."""
    return len(loc) == 1 and isinstance(loc[0], str)


def check_parameters(obj: Any, *, where: str | None = None) -> None:
    """Checks a plugin object's parameters against the types and ranges its
    ``__init__`` declares (``m: Annotated[int, Field(ge=1)]``, ``Literal[...]``),
    those of every class up its hierarchy included: the same check, with the same
    sentence, as a config's section gets in
    [`check_kwargs()`][lfbd.registry.check_kwargs]. lfbd's `Encoder` calls it when an
    encoder is built or its parameters are set, so an encoder made in Python with a
    bad value fails at once, as a config would.

    Args:
        obj: A plugin instance whose parameters are attributes of the same name
            (scikit-learn's convention).
        where: How to name it; default its class name (``GMMTopMEncoder.m = 0: ...``).

    Raises:
        PluginParameterError: One sentence naming ``where.parameter``.
    """
    label = where or type(obj).__name__
    hints: dict[str, Any] = {}
    for cls in type(obj).__mro__:
        if "__init__" in vars(cls) and cls is not object:
            for name, annotation in _type_hints(cls).items():
                hints.setdefault(name, annotation)
    for name, annotation in hints.items():
        if name != "return" and hasattr(obj, name):
            _check_type(annotation, getattr(obj, name), f"{label}.{name}", name)
