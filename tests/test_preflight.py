"""Before its search, a run checks that its archive and its checkpoint can be saved:
a plugin that would lose the run is refused in one sentence, nothing computed, no
folder left."""

from __future__ import annotations

import pytest

from lfbd.archives import hashed
from lfbd.cli._main import main
from lfbd.emitters import gaussian
from lfbd.registry import _plugins as plugins


def emitter_with_a_hook(archive, *, bounds, batch_size, seed=None):
    """The built-in Gaussian emitter holding a lambda, which no pickle can save."""
    emitter = gaussian(archive, bounds=bounds, batch_size=batch_size, seed=seed)
    emitter.on_ask = lambda: None
    return emitter


def archive_with_notes(*, extra_fields=None, **kwargs):
    """The hashed archive with an extra field of Python objects."""
    return hashed(extra_fields={**(extra_fields or {}), "note": ((), object)}, **kwargs)


def _refused(tmp_path, capsys, kind: str, name: str, factory, key: str) -> str:
    plugins.register(kind, name, factory)
    out = tmp_path / "run"
    try:
        sets = [f"{key}={name}", "evaluations=400", "initial_samples=200"]
        tokens = [token for item in sets for token in ("--set", item)]
        command = ["run", "planning-multimodal", "--out", str(out), "--no-progress"]
        code = main([*command, *tokens])
    finally:
        plugins.unregister(kind, name)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert not out.exists(), "nothing was computed: no folder is left"
    return err


def test_an_emitter_a_checkpoint_cannot_hold_is_refused(tmp_path, capsys):
    err = _refused(
        tmp_path, capsys, "emitters", "hooked", emitter_with_a_hook, "emitters.0.name"
    )
    assert "emitter 'hooked' (GaussianEmitter) cannot be saved in a checkpoint" in err
    assert "could not be resumed" in err


def test_an_archive_field_no_plain_file_holds_is_refused(tmp_path, capsys):
    err = _refused(
        tmp_path, capsys, "archives", "noted", archive_with_notes, "archive.name"
    )
    assert "archive 'noted' has the field 'note' of dtype object" in err
    assert "keep archive fields numeric" in err


def test_the_check_runs_without_a_folder_too():
    import lfbd

    plugins.register("archives", "noted", archive_with_notes)
    try:
        with pytest.raises(lfbd.LfbdError, match="field 'note'"):
            lfbd.run(
                "planning-multimodal",
                ["archive.name=noted", "evaluations=400", "initial_samples=200"],
                save=False,
                progress=False,
            )
    finally:
        plugins.unregister("archives", "noted")
