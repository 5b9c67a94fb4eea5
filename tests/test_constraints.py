"""Declared parameter constraints: one declaration in a plugin's signature, checked
with the same sentence in a config and when the class is built or set in Python."""

from __future__ import annotations

import pytest

from lfbd.config._loading import load_config
from lfbd.config._tree import ConfigError
from lfbd.encoders import GMMTopMEncoder, GMMTopMLikelihoodEncoder
from lfbd.registry import _plugins as plugins
from lfbd.registry._constraints import PositiveFinite, PositiveInt
from lfbd.registry._plugins import PluginParameterError, check_parameters
from lfbd_kmeans import KMeansTopMEncoder


@pytest.mark.parametrize(
    ("cls", "key", "value", "says"),
    [
        (GMMTopMEncoder, "m", 0, "Input should be greater than or equal to 1"),
        (GMMTopMEncoder, "n_components", "many", "or Input should be 'auto'"),
        (GMMTopMEncoder, "covariance_type", "round", "Input should be 'full'"),
        (GMMTopMEncoder, "reg_covar", -1.0, "greater than or equal to 0"),
        (GMMTopMLikelihoodEncoder, "likelihood_bins", 0, "greater than or equal"),
        (KMeansTopMEncoder, "n_clusters", 0, "greater than or equal to 1"),
    ],
)
def test_python_and_config_say_the_same_sentence(cls, key, value, says):
    with pytest.raises(PluginParameterError) as in_python:
        cls(**{key: value})
    python = str(in_python.value)
    assert python.startswith(f"{cls.__name__}.{key} = {value!r}: ") and says in python
    name = {
        GMMTopMEncoder: "gmm-topm",
        GMMTopMLikelihoodEncoder: "gmm-topm-likelihood",
        KMeansTopMEncoder: "kmeans-topm",
    }[cls]
    with pytest.raises(ConfigError) as in_config:
        load_config(
            "planning-multimodal", [f"encoder.name={name}", f"encoder.{key}={value!r}"]
        )
    assert python.removeprefix(cls.__name__) in str(in_config.value)


def test_set_params_is_checked_too():
    encoder = GMMTopMEncoder()
    with pytest.raises(PluginParameterError, match=r"GMMTopMEncoder\.m = -2"):
        encoder.set_params(m=-2)


def test_a_subclass_is_checked_once_it_has_set_its_own_parameters():
    class Wider(GMMTopMEncoder):
        def __init__(self, *, width: PositiveFinite = 1.0, **kwargs) -> None:
            super().__init__(**kwargs)
            self.width = width

    assert Wider(width=2.0, m=3).m == 3
    with pytest.raises(PluginParameterError, match=r"Wider\.width = 0\.0"):
        Wider(width=0.0)
    with pytest.raises(PluginParameterError, match=r"Wider\.m = 0"):
        Wider(m=0)  # the parent's declarations hold for the subclass


def test_any_plugin_object_can_be_checked():
    class Emitterish:
        def __init__(self, *, count: PositiveInt = 1) -> None:
            self.count = count

    thing = Emitterish()
    thing.count = 0
    with pytest.raises(PluginParameterError, match=r"^thing\.count = 0: "):
        check_parameters(thing, where="thing")


def test_the_relations_between_parameters_stay_in_fit():
    from lfbd.envs import PlanningEnvironment

    encoder = GMMTopMEncoder(n_components=3, m=5)  # each valid on its own
    with pytest.raises(ValueError, match="m=5 exceeds the number of mixture"):
        encoder.fit(PlanningEnvironment().demos())
    assert plugins.load("encoders", "gmm-topm") is GMMTopMEncoder
