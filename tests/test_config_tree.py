"""lfbd.config._tree: overrides' relative file paths resolve where they were written."""

from __future__ import annotations

from pathlib import Path

import pytest

from lfbd.config._loading import load_config
from lfbd.config._overrides import parse_override
from lfbd.config._tree import anchor_override

FOLDER = Path("/somewhere")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("demos.path=d.npz", "/somewhere/d.npz"),
        ("demos={path: d.npz}", {"path": "/somewhere/d.npz"}),
        # A callback's log_dir is relative to the run folder, not anchored.
        ("callbacks.0.log_dir=tb", "tb"),
        (
            "callbacks=[{name: tensorboard, log_dir: tb}]",
            [{"name": "tensorboard", "log_dir": "tb"}],
        ),
        ("demos.path=/abs/d.npz", "/abs/d.npz"),
        ("encoder.m=4", 4),
        ("callbacks.0.name=tensorboard", "tensorboard"),
        ("demos.environment=planning", "planning"),
    ],
)
def test_an_override_is_anchored_where_it_was_written(text, expected):
    assert anchor_override(parse_override(text), FOLDER).value == expected


def test_a_deletion_is_left_alone():
    override = parse_override("~demos.path")
    assert anchor_override(override, FOLDER) is override


def test_set_paths_resolve_from_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = load_config(
        "planning-multimodal",
        ["demos.path=mine.npz", "callbacks=[{name: tensorboard, log_dir: tb}]"],
    )
    assert config.demos.path == str(tmp_path / "mine.npz")
    assert config.callbacks[0].kwargs["log_dir"] == "tb"  # the run folder's
    as_dict = load_config({**config.to_dict(), "demos": {"path": "other.npz"}})
    assert as_dict.demos.path == str(tmp_path / "other.npz")
