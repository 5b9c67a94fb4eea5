"""Declared parameter constraints: the types a plugin annotates its parameters with,
checked once where the parameter is set, in a config or in Python.

A plugin declares its parameters' types and ranges in its ``__init__`` (or factory)
signature, with these names or any ``typing.Annotated[..., pydantic.Field(...)]`` /
``Literal[...]``; lfbd checks them when a config is resolved
([`lfbd.registry.check_kwargs()`][lfbd.registry.check_kwargs]) and, for an encoder,
when it is built or its parameters are set in Python
([`lfbd.registry.check_parameters()`][lfbd.registry.check_parameters]), with the same
sentence. ``fit`` keeps only the checks that relate parameters to each other or to
the data (``m <= n_components``).

```python
from lfbd.registry._constraints import PositiveInt

class MyEncoder(Encoder):
    def __init__(self, *, n_clusters: PositiveInt = 20, m: PositiveInt = 6): ...
```
"""

from __future__ import annotations

import re
import typing
from typing import Annotated, Any, TypeVar

from pydantic import Field, Strict

#: An integer of at least 1 (a count: components, code length, restarts).
PositiveInt = Annotated[int, Field(ge=1)]
#: An integer of at least 0.
NonNegativeInt = Annotated[int, Field(ge=0)]
#: A finite number greater than 0 (a step size, a scale).
PositiveFinite = Annotated[float, Field(gt=0, allow_inf_nan=False)]
#: A finite number of at least 0 (a regularisation).
NonNegativeFinite = Annotated[float, Field(ge=0, allow_inf_nan=False)]
#: ``True`` or ``False`` only (not ``1``, ``"yes"``).
StrictBool = Annotated[bool, Strict()]


class _ForwardedMarker:
    """The metadata of `Forwarded`."""

    def __repr__(self) -> str:
        return "FORWARDED"


#: Marks a parameter whose value a plugin hands on to a third party's constructor.
FORWARDED = _ForwardedMarker()

_T = TypeVar("_T")

#: A parameter forwarded to a third party (``gymnasium.make``'s keyword arguments, a
#: simulator's config): ``env_kwargs: Forwarded[dict[str, Any]] | None``. Third-party
#: code may import whatever a string names (highway-env imports its
#: ``other_vehicles_type`` with ``importlib``), so a config is refused where any
#: string inside such a value names a module, class or function path
#: ([`import_paths()`][lfbd.registry._constraints.import_paths]), unless the user passes
#: ``--allow-import-targets`` for a config they wrote.
Forwarded = Annotated[_T, FORWARDED]

# "package.module.Attr" or "package.module:Attr": what importlib-based loaders take.
_IMPORT_PATH = re.compile(
    r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)+"
    r"|[A-Za-z_][A-Za-z0-9_.]*:[A-Za-z_][A-Za-z0-9_.]*"
)


def import_paths(value: Any, where: str = "") -> list[tuple[str, str]]:
    """Every string inside ``value`` (nested lists and mappings included) that has the
    form of an import path, ``"package.module.Attr"`` or ``"package.module:Attr"``.

    Args:
        value: A parameter's value.
        where: Its name, the prefix of the locations returned.

    Returns:
        ``[(location, string), ...]``, e.g. ``[("env_kwargs.config.other_vehicles_type",
        "evilmod.Vehicle")]``, in the order found.
    """
    found: list[tuple[str, str]] = []
    stack: list[tuple[str, Any]] = [(where, value)]
    while stack:
        location, item = stack.pop()
        if isinstance(item, str):
            if _IMPORT_PATH.fullmatch(item):
                found.append((location, item))
        elif isinstance(item, dict):
            entries = [
                (f"{location}.{key}" if location else str(key), v)
                for key, v in item.items()
            ]
            stack.extend(reversed(entries))
        elif isinstance(item, list | tuple):
            stack.extend(reversed([(f"{location}.{i}", v) for i, v in enumerate(item)]))
    return found


def is_forwarded(annotation: Any) -> bool:
    """Whether an annotation (or a member of its union) is marked
    `Forwarded`."""
    if FORWARDED in getattr(annotation, "__metadata__", ()):
        return True
    return any(is_forwarded(arg) for arg in typing.get_args(annotation))
