"""A Ray cluster is joined only when the user names it, never because a file does.

Ray hands results back as pickles, so whoever runs a cluster could run code in the
process that joins it. A config file, a sweep file or a run folder written by
someone else may therefore not set the ``address`` of an evaluator section (the
search's ``evaluator`` or the constraint checks' ``constraint_evaluator``) to
anything but ``local``; the user gives it (``--ray-address``, an override in
Python).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

from lfbd.config._overrides import Override, last_setter
from lfbd.config._schema import ExperimentConfig
from lfbd.config._tree import ConfigError

#: The config keys that hold an evaluator section.
EVALUATOR_KEYS = ("evaluator", "constraint_evaluator")


class ClusterChoiceError(ConfigError):
    """A file, not the user, names the Ray cluster to join."""


def refuse_a_cluster_chosen_by_a_file(
    experiment: ExperimentConfig,
    label: str,
    applied: Sequence[Override],
    instead: Literal["refuse", "local"],
) -> ExperimentConfig:
    """Refuses (`ClusterChoiceError`) an evaluator section whose Ray address other
    than ``local`` came from a file, not from the user's ``applied`` overrides.

    ``instead="local"`` keeps such a config with local rollouts instead (a saved
    run read back for analysis): the search's ``evaluator`` becomes ``local``, and
    a ``constraint_evaluator`` is dropped (the constraint checks then use the
    search's).
    """
    for key in EVALUATOR_KEYS:
        section = getattr(experiment, key)
        address = None if section is None else section.kwargs.get("address")
        if section is None or section.name != "ray" or address in (None, "local"):
            continue
        setter = last_setter(applied, (key, "address"))
        if setter is not None and not setter.from_file:
            continue
        if instead == "local":
            local = type(section)(name="local") if key == "evaluator" else None
            experiment = experiment.model_copy(update={key: local})
            continue
        where = label if setter is None else setter.describe()
        flag = "--ray-address " if key == "evaluator" else f"--set {key}.address="
        raise ClusterChoiceError(
            f"{where}: {key}.address = {address!r} would join a Ray cluster that a "
            "file chose, and a cluster's results are pickles that can run code here. "
            f"Give the address yourself: {flag}{address} (in Python, the override "
            f"{key}.address={address})."
        )
    return experiment
