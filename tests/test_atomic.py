"""lfbd.utils._atomic: the one writer every lfbd file goes through."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from lfbd.utils import _atomic as atomic
from lfbd.utils._atomic import atomic_path, atomic_write_bytes, atomic_write_text


class Boom(Exception):
    pass


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "summary.json"
    atomic_write_text(path, "old")
    with pytest.raises(Boom), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise Boom
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_the_file_and_then_its_folder_are_flushed(tmp_path, monkeypatch):
    synced: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(descriptor):
        target = os.readlink(f"/proc/self/fd/{descriptor}")
        synced.append("folder" if os.path.isdir(target) else "file")
        real_fsync(descriptor)

    def replace(source, target):
        synced.append("rename")
        real_replace(source, target)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    monkeypatch.setattr(atomic.os, "replace", replace)
    atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01")
    assert synced == ["file", "rename", "folder"]
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01"


def test_the_file_gets_the_mode_open_would_give_it(tmp_path):
    umask = os.umask(0)  # read the process's umask (and put it back)
    os.umask(umask)
    atomic_write_text(tmp_path / "x.txt", "x")
    mode = stat.S_IMODE((tmp_path / "x.txt").stat().st_mode)
    assert mode == 0o666 & ~umask  # not mkstemp's 0o600


def test_every_file_writer_of_lfbd_goes_through_it(tmp_path, monkeypatch):
    """The checkpoint, encoder and archive writers write through atomic_path (and so
    leave no temporary behind when they fail half-way)."""
    from lfbd.encoders import GMMTopMEncoder
    from lfbd.envs import PlanningEnvironment
    from lfbd.store._checkpoints import write_checkpoint
    from lfbd.store._encoder_files import save_encoder

    calls: list[str] = []
    real = atomic.atomic_path

    def counting(path):
        calls.append(os.path.basename(path))
        return real(path)

    import lfbd.store._archive_file
    import lfbd.store._checkpoints
    import lfbd.store._encoder_files

    for module in (
        lfbd.store._checkpoints,
        lfbd.store._encoder_files,
        lfbd.store._archive_file,
    ):
        monkeypatch.setattr(module, "atomic_path", counting)
    write_checkpoint(tmp_path / "checkpoints", 1, {"x": 1}, identity="i")
    encoder = GMMTopMEncoder(n_components=3, m=2).fit(PlanningEnvironment().demos())
    save_encoder(encoder, "gmm-topm", tmp_path)
    from lfbd.archives import hashed
    from lfbd.store._archive_file import save_archive

    archive = hashed(
        solution_dim=2, measure_space=encoder.measure_space, extra_fields={}, seed=0
    )
    archive.add(
        np.zeros((1, 2)), [1.0], encoder.encode(PlanningEnvironment().demos())[:1]
    )
    save_archive(
        tmp_path / "archive.npz",
        archive,
        archive_type="hashed",
        archive_kwargs={},
        encoder="gmm-topm",
        measure_space=encoder.measure_space,
        extra_fields={},
        qd_score_offset=0.0,
    )
    assert calls[0].startswith("checkpoint-")
    assert "encoder.npz" in calls
    assert "archive.npz" in calls
