"""Package faces whose names are imported on first use (PEP 562).

A face lists its public names and the private module of each; the module is imported
when a name is first asked for, so that ``import lfbd.store`` (or any of its modules,
which imports the package first) does not pay for ribs, pandas or matplotlib until
something needs them: the command line's ``lfbd --help`` stays fast.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(
    package: str, where: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of the face of ``package``.

    Args:
        package: The package's name (its ``__name__``).
        where: Public name -> the module of the package that defines it (``"_layout"``;
            a name that is itself a module of the package maps to itself).
    """

    def __getattr__(name: str) -> Any:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = importlib.import_module(f"{package}.{where[name]}")
        value = module if where[name] == name else getattr(module, name)
        setattr(sys.modules[package], name, value)  # asked once
        return value

    def __dir__() -> list[str]:
        return sorted(set(where) | set(vars(sys.modules[package])))

    return __getattr__, __dir__
