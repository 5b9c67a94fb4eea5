"""Declared parameter constraints: the types a plugin annotates its parameters with,
checked once where the parameter is set, in a config or in Python.

A plugin declares its parameters' types and ranges in its ``__init__`` (or factory)
signature, with these names or any ``typing.Annotated[..., pydantic.Field(...)]`` /
``Literal[...]``; lfbd checks them when a config is resolved
([`lfbd.plugins.check_kwargs()`][lfbd.plugins.check_kwargs]) and, for an encoder,
when it is built or its parameters are set in Python
([`lfbd.plugins.check_parameters()`][lfbd.plugins.check_parameters]), with the same
sentence. ``fit`` keeps only the checks that relate parameters to each other or to
the data (``m <= n_components``).

```python
from lfbd.constraints import PositiveInt

class MyEncoder(Encoder):
    def __init__(self, *, n_clusters: PositiveInt = 20, m: PositiveInt = 6): ...
```
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, Strict

__all__ = [
    "NonNegativeFinite",
    "NonNegativeInt",
    "PositiveFinite",
    "PositiveInt",
    "StrictBool",
]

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
