"""lfbd: learning a diverse repertoire of policies from behaviourally diverse demos.

The main entry points, each what the command of the same name does:

```python
import lfbd

result = lfbd.run("planning-multimodal", overrides=["evaluations=20000"])
again = lfbd.load_run(result.path)
again.archive.data(return_type="pandas")
lfbd.analyse(again)        # analysis.json: coverage, modes, beyond the demos
lfbd.plot(again)           # trajectories.png, archive_growth.png
lfbd.views.search.by_likelihood(again, n=10)
lfbd.resume("runs/stopped-early")
lfbd.ablate("encodings", seeds=[0], overrides=["evaluations=20000"])
lfbd.load_sweep("encodings").cell_overrides()
```

In a notebook a [`Run`][lfbd.Run] displays itself (its figures and trajectory plot)
and has the commands as methods: ``run.plot(kind="archive")``, ``run.figure()``,
``run.search(likelihood="most")``, ``run.analyse()``, ``run.export("minari")``,
``run.report()``.

The names below are imported on first use (PEP 562), so that ``import lfbd`` and the
command line's ``lfbd --help`` / ``lfbd plugins`` do not pay for ribs, scikit-learn and
numba until a run needs them.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "ExperimentConfig",
    "LfbdError",
    "Run",
    "__version__",
    "ablate",
    "analyse",
    "load_config",
    "load_run",
    "load_sweep",
    "plot",
    "resume",
    "run",
]

#: Public name -> module that defines it (``module:attribute`` when named otherwise).
_LAZY = {
    "ConfigError": "lfbd.config",
    "ExperimentConfig": "lfbd.config",
    "load_config": "lfbd.config",
    "LfbdError": "lfbd.errors",
    "Run": "lfbd._run",
    "load_run": "lfbd._run",
    "analyse": "lfbd._run",
    "plot": "lfbd._run",
    "run": "lfbd._runner",
    "resume": "lfbd._runner",
    "ablate": "lfbd.sweeps",
    "load_sweep": "lfbd.sweeps",
}

if TYPE_CHECKING:  # pragma: no cover
    from lfbd._run import Run, analyse, load_run, plot
    from lfbd._runner import resume, run
    from lfbd.config import ConfigError, ExperimentConfig, load_config
    from lfbd.errors import LfbdError
    from lfbd.sweeps import ablate, load_sweep


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, _, attribute = _LAZY[name].partition(":")
        value = getattr(importlib.import_module(module), attribute or name)
        globals()[name] = value
        return value
    if not name.startswith("_") and importlib.util.find_spec(f"lfbd.{name}"):
        return importlib.import_module(f"lfbd.{name}")  # lfbd.envs, lfbd.views, ...
    raise AttributeError(f"module 'lfbd' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public names and the public submodules (not this file's own imports)."""
    submodules = {m.name for m in pkgutil.iter_modules(__path__) if m.name[0] != "_"}
    return sorted(set(__all__) | submodules)
