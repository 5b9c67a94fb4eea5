"""The entry-point plugin registry."""

import importlib.metadata as metadata
import inspect
import sys
import types

import pytest

from lfbd.encoders import GMMTopMEncoder
from lfbd.registry import _plugins as plugins


def test_builtins_are_found_through_entry_points_with_their_distribution():
    encoders = plugins.available("encoders")
    assert {"gmm-topm", "gmm-topm-likelihood", "gmm-frequency"} <= set(encoders)
    assert encoders["gmm-topm"].startswith("lfbd ")
    assert {"hashed", "grid", "cvt"} <= set(plugins.available("archives"))
    assert {"gaussian", "iso-line", "cma-me"} <= set(plugins.available("emitters"))
    assert {"planning", "planning-second-obstacle"} <= set(
        plugins.available("environments")
    )


def test_load_by_name_and_by_explicit_path():
    assert plugins.load("encoders", "gmm-topm") is GMMTopMEncoder
    assert plugins.load("encoders", "lfbd.encoders:GMMTopMEncoder") is GMMTopMEncoder


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(
        plugins.PluginError, match=r"Did you mean 'gmm-topm'.*gmm-frequency"
    ):
        plugins.load("encoders", "gmm-top")


def test_unknown_kind():
    with pytest.raises(plugins.PluginError, match="Unknown plugin kind"):
        plugins.load("widgets", "x")


def test_register_for_notebooks_and_refuse_silent_overwrite():
    class Mine:
        pass

    plugins.register("encoders", "mine", Mine)
    try:
        assert plugins.load("encoders", "mine") is Mine
        assert plugins.available("encoders")["mine"] == "<registered>"
        with pytest.raises(plugins.PluginError, match="already taken"):
            plugins.register("encoders", "mine", Mine)
        with pytest.raises(plugins.PluginError, match="already taken"):
            plugins.register("encoders", "gmm-topm", Mine)
    finally:
        plugins.unregister("encoders", "mine")
    assert "mine" not in plugins.available("encoders")


class FakeDist:
    def __init__(self, name):
        self.metadata = {"Name": name}
        self.version = "1.0"


def fake_entry_point(name, value, dist):
    ep = metadata.EntryPoint(name, value, "lfbd.encoders")
    return ep._for(FakeDist(dist)) if hasattr(ep, "_for") else ep


@pytest.fixture
def extra_entry_points(monkeypatch):
    """Adds fake third-party entry points to the encoders group."""
    real = metadata.entry_points

    def install(*eps):
        class WithTheExtra:
            """All entry points (one scan), the fake ones among the encoders."""

            def __init__(self, everything):
                self.everything = everything

            def select(self, group):
                found = list(self.everything.select(group=group))
                return found + list(eps) if group == "lfbd.encoders" else found

        def entry_points(**kwargs):
            if kwargs:
                return WithTheExtra(real()).select(**kwargs)
            return WithTheExtra(real())

        monkeypatch.setattr(metadata, "entry_points", entry_points)

    return install


def test_broken_plugin_is_reported_and_does_not_break_the_others(extra_entry_points):
    extra_entry_points(
        fake_entry_point("broken", "lfbd_no_such_module:Encoder", "lfbd-broken")
    )
    with pytest.raises(
        plugins.PluginError,
        match=r"entry point lfbd.encoders:broken.*ModuleNotFoundError",
    ):
        plugins.load("encoders", "broken")
    assert plugins.load("encoders", "gmm-topm") is GMMTopMEncoder
    assert "broken" in plugins.available("encoders")


def test_same_name_from_two_distributions_names_both(extra_entry_points):
    extra_entry_points(
        fake_entry_point("twin", "lfbd.encoders:GMMTopMEncoder", "pkg-one"),
        fake_entry_point("twin", "lfbd.encoders:GMMFrequencyEncoder", "pkg-two"),
    )
    with pytest.raises(plugins.PluginError, match=r"pkg-one 1\.0, pkg-two 1\.0"):
        plugins.load("encoders", "twin")


def test_loading_is_lazy(extra_entry_points, monkeypatch):
    module = types.ModuleType("lfbd_lazy_probe")
    module.Encoder = object
    extra_entry_points(fake_entry_point("lazy", "lfbd_lazy_probe:Encoder", "lfbd-lazy"))
    imported = []
    real_import = plugins.importlib.import_module

    def spy(name, *args):
        imported.append(name)
        if name == "lfbd_lazy_probe":
            return module
        return real_import(name, *args)

    monkeypatch.setattr(plugins.importlib, "import_module", spy)
    plugins.available("encoders")
    plugins.load("encoders", "gmm-topm")
    assert "lfbd_lazy_probe" not in imported
    assert plugins.load("encoders", "lazy") is object
    assert "lfbd_lazy_probe" in imported
    assert "lfbd_lazy_probe" not in sys.modules


def test_the_run_loop_passes_exactly_the_documented_keywords(tmp_path):
    """``plugins.SUPPLIED_BY_LFBD`` (what a config may not set) is what lfbd gives."""
    import lfbd
    from lfbd.archives import hashed
    from lfbd.emitters import gaussian
    from lfbd.evaluators import LocalEvaluator

    seen = {}

    def spy(kind, target):
        def factory(*args, **kwargs):
            bound = inspect.signature(target).bind(*args, **kwargs)
            seen[kind] = set(bound.arguments)
            return target(*args, **kwargs)

        return factory

    names = {"archives": hashed, "emitters": gaussian, "evaluators": LocalEvaluator}
    for kind, target in names.items():
        plugins.register(kind, f"spy-{kind}", spy(kind, target))
    try:
        lfbd.run(
            "planning-lower",
            overrides=[
                "evaluations=1000",
                "initial_samples=500",
                "batch_size=500",
                "archive.name=spy-archives",
                "emitters.0.name=spy-emitters",
                "evaluator.name=spy-evaluators",
            ],
            save=False,
            progress=False,
        )
    finally:
        for kind in names:
            plugins.unregister(kind, f"spy-{kind}")
    for kind in names:
        assert seen[kind] == set(plugins.SUPPLIED_BY_LFBD[kind]), kind
