"""lfbd: learning a diverse repertoire of policies from behaviourally diverse demos.

The main entry points::

    import lfbd

    result = lfbd.run("planning-multimodal", overrides=["evaluations=20000"])
    again = lfbd.load_run(result.path)
    again.archive.data(return_type="pandas")
"""

from lfbd.config import ConfigError, ExperimentConfig, load_config
from lfbd.runner import Run, load_run, run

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
