"""Config composition: plugin sections as config groups, ``~key``, whole sections,
errors that name the override."""

import pytest

from lfbd.config._loading import load_config
from lfbd.config._overrides import (
    Override,
    OverrideError,
    apply_overrides,
    as_overrides,
    merge,
    parse_override,
)
from lfbd.config._tree import ConfigError

GMM = {"name": "gmm-topm", "n_components": 20, "m": 6}


def test_a_new_plugin_name_empties_its_section():
    tree = {"encoder": dict(GMM)}
    apply_overrides(tree, as_overrides(["encoder.name=gmm-frequency"]))
    assert tree == {"encoder": {"name": "gmm-frequency"}}


def test_the_same_name_keeps_the_section():
    tree = {"encoder": dict(GMM)}
    apply_overrides(tree, as_overrides(["encoder.name=gmm-topm", "encoder.m=3"]))
    assert tree == {"encoder": {**GMM, "m": 3}}


def test_a_name_override_applies_before_the_keys_of_its_section():
    for order in (
        ["encoder.name=gmm-frequency", "encoder.n_components=5"],
        ["encoder.n_components=5", "encoder.name=gmm-frequency"],
    ):
        tree = {"encoder": dict(GMM)}
        apply_overrides(tree, as_overrides(order))
        assert tree == {"encoder": {"name": "gmm-frequency", "n_components": 5}}


def test_a_whole_section_value_replaces_the_section():
    tree = {"encoder": dict(GMM)}
    apply_overrides(tree, as_overrides(["encoder={name: gmm-topm, m: 2}"]))
    assert tree == {"encoder": {"name": "gmm-topm", "m": 2}}


def test_tilde_removes_one_key_and_names_a_missing_one():
    tree = {"encoder": dict(GMM), "emitters": [{"name": "gaussian", "sigma": 0.5}]}
    apply_overrides(tree, as_overrides(["~encoder.m", "~emitters.0.sigma"]))
    assert tree == {
        "encoder": {"name": "gmm-topm", "n_components": 20},
        "emitters": [{"name": "gaussian"}],
    }
    with pytest.raises(OverrideError, match=r"~encoder.m.*no key 'encoder.m'"):
        apply_overrides(tree, as_overrides(["~encoder.m"]))
    # The mapping form (the Python API, sweep files).
    apply_overrides(tree, as_overrides({"~encoder.n_components": None}))
    assert tree["encoder"] == {"name": "gmm-topm"}


def test_list_entries_are_sections_and_can_be_appended():
    tree = {"emitters": [{"name": "gaussian", "sigma": 0.5}]}
    apply_overrides(
        tree,
        as_overrides(["emitters.0.name=iso-line", "emitters.1={name: gaussian}"]),
    )
    assert tree == {"emitters": [{"name": "iso-line"}, {"name": "gaussian"}]}
    with pytest.raises(OverrideError, match="index 5 is out of range"):
        apply_overrides(tree, as_overrides(["emitters.5.sigma=1"]))


def test_merge_follows_the_section_rule():
    base = {"name": "a", "encoder": dict(GMM), "archive": {"name": "cvt", "cells": 9}}
    child = {"name": "b", "encoder": {"m": 3}, "archive": {"name": "hashed"}}
    merged = merge(base, child)
    assert merged == {
        "name": "b",  # the top-level run name is not a section
        "encoder": {**GMM, "m": 3},
        "archive": {"name": "hashed"},
    }
    assert base["encoder"] == GMM  # inputs untouched


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("oops", "not of the form key=value"),
        ("encoder={name: [x", "not valid YAML"),
        ("~", "a removal is written ~key"),
        ("a..b=1", "is not a dotted key"),
        ("evaluations.x=1", "neither a mapping nor a list"),
    ],
)
def test_malformed_overrides_are_named(text, message):
    with pytest.raises((OverrideError, ConfigError), match=message):
        apply_overrides(
            {"evaluations": 5}, [parse_override(text, source=f"--set {text}")]
        )


BASE = {
    "name": "t",
    "evaluations": 2000,
    "initial_samples": 500,
    "batch_size": 100,
    "environment": {"name": "planning"},
    "encoder": dict(GMM),
    "emitters": [{"name": "gaussian", "sigma": 0.3}],
}


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("evaluations=-5", r"^--set evaluations=-5: config key 'evaluations' = -5"),
        ("encoder.mm=1", r"^--set encoder.mm=1: encoder.mm is not a parameter"),
        ("encoder.name=nope", r"^--set encoder.name=nope: encoder.name: Unknown"),
        ("seed=-1", r"^--set seed=-1: config key 'seed' = -1"),
        ("emitters.0.sigma=0", r"^--set emitters.0.sigma=0: emitters.0.sigma = 0"),
        ("emitters.0.sigma=.nan", r"^--set emitters.0.sigma=.nan: emitters.0.sigma"),
        ("initial_samples=9999", r"^--set initial_samples=9999: initial_samples"),
    ],
)
def test_errors_caused_by_an_override_name_the_override(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(BASE, as_overrides([override], "--set"))


def test_errors_of_the_file_name_the_file(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("base: planning-multimodal\nencoder: {mm: 3}\n")
    with pytest.raises(ConfigError, match=r"c.yaml.*encoder.mm is not a parameter"):
        load_config(path, as_overrides(["evaluations=50000"], "--set"))


def test_the_seed_argument_is_validated():
    with pytest.raises(ConfigError, match=r"seed -1: config key 'seed' = -1"):
        load_config(BASE, seed=-1)


def test_override_objects_keep_their_source():
    o = Override("encoder.m", 2, source="sweep.yaml cell 'x': encoder.m=2")
    assert load_config(BASE, [o]).encoder.kwargs["m"] == 2
    with pytest.raises(ConfigError, match=r"^sweep.yaml cell 'x': encoder.m=2"):
        load_config(BASE, [Override("encoder.m", "abc", source=o.source)])


def test_removing_a_key_of_the_plugin_switched_from_is_allowed():
    tree = {"encoder": dict(GMM)}
    apply_overrides(
        tree,
        as_overrides(
            ["~encoder.n_components", "~encoder.m", "encoder.name=gmm-frequency"]
        ),
    )
    assert tree == {"encoder": {"name": "gmm-frequency"}}


@pytest.mark.parametrize(("text", "value"), [("1e-6", 1e-6), ("2.5E+3", 2500.0)])
def test_exponent_floats_are_numbers_as_in_yaml_1_2(text, value):
    # PyYAML's YAML 1.1 reads 1e-6 as a string, which reached scikit-learn as one.
    config = load_config("planning-lower", [f"encoder.reg_covar={text}"])
    assert config.encoder.kwargs["reg_covar"] == value
    assert parse_override("name=1e5x").value == "1e5x"
