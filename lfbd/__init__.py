"""lfbd: learning a diverse repertoire of policies from behaviourally diverse demos.

The main entry points:

```python
import lfbd

result = lfbd.run("planning-multimodal", overrides=["evaluations=20000"])
again = lfbd.load_run(result.path)
again.archive.data(return_type="pandas")
```

The names below are imported on first use (PEP 562), so that ``import lfbd`` and the
command line's ``lfbd --help`` / ``lfbd plugins`` do not pay for ribs, scikit-learn and
numba until a run needs them.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "ExperimentConfig",
    "Run",
    "__version__",
    "load_config",
    "load_run",
    "run",
]

#: Public name -> module that defines it.
_LAZY = {
    "ConfigError": "lfbd.config",
    "ExperimentConfig": "lfbd.config",
    "load_config": "lfbd.config",
    "Run": "lfbd.run_folder",
    "load_run": "lfbd.run_folder",
    "run": "lfbd.runner",
}

if TYPE_CHECKING:  # pragma: no cover
    from lfbd.config import ConfigError, ExperimentConfig, load_config
    from lfbd.run_folder import Run, load_run
    from lfbd.runner import run


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if not name.startswith("_") and importlib.util.find_spec(f"lfbd.{name}"):
        return importlib.import_module(f"lfbd.{name}")  # lfbd.envs, lfbd.runner, ...
    raise AttributeError(f"module 'lfbd' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
