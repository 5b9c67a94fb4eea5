"""Every error lfbd raises on purpose derives from lfbd.LfbdError (and keeps its
built-in base), so that ``except lfbd.LfbdError`` catches every refusal."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import lfbd
from lfbd.errors import LfbdError


def _error_classes() -> list[type]:
    found = []
    for info in pkgutil.walk_packages(lfbd.__path__, "lfbd."):
        if info.name.startswith("lfbd.experiments"):
            continue
        module = importlib.import_module(info.name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            defined_here = cls.__module__ == module.__name__
            if defined_here and issubclass(cls, Exception) and not _private(cls):
                found.append(cls)
    return found


def _private(cls: type) -> bool:
    return cls.__name__.startswith("_")


ERRORS = _error_classes()


def test_the_walk_finds_lfbds_errors():
    names = {cls.__name__ for cls in ERRORS}
    expected = {"ConfigError", "PluginError", "EncoderStateError", "CheckpointError"}
    assert expected <= names


def _label(cls: type) -> str:
    return f"{cls.__module__}.{cls.__name__}"


@pytest.mark.parametrize("cls", ERRORS, ids=_label)
def test_every_error_derives_from_the_root(cls):
    assert issubclass(cls, LfbdError)


def test_the_root_is_at_the_top_and_catches_bad_input(tmp_path):
    assert lfbd.LfbdError is LfbdError
    with pytest.raises(lfbd.LfbdError):
        lfbd.load_config({"name": "x", "no_such_key": 1})


def test_a_ctrl_c_is_not_an_error():
    from lfbd._runner import RunInterrupted

    assert not issubclass(RunInterrupted, Exception)
