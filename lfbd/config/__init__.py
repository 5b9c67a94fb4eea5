"""Experiment configs: the schema, loading a file and its ``base:`` tree, ``--set``
overrides, the plugin sections, the catalog of named experiments and sweeps, and the
rule for a config's cluster address.
"""

from lfbd.config._catalog import ExperimentNotFoundError, experiments, sweeps
from lfbd.config._loading import load_config
from lfbd.config._overrides import (
    Override,
    OverrideError,
    apply_overrides,
    as_overrides,
    parse_override,
)
from lfbd.config._schema import ExperimentConfig
from lfbd.config._tree import (
    ConfigError,
    config_path,
    load_config_tree,
    missing_plugins,
)

__all__ = [
    "ConfigError",
    "ExperimentConfig",
    "ExperimentNotFoundError",
    "Override",
    "OverrideError",
    "apply_overrides",
    "as_overrides",
    "config_path",
    "experiments",
    "load_config",
    "load_config_tree",
    "missing_plugins",
    "parse_override",
    "sweeps",
]
