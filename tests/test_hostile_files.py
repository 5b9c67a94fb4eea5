"""Files and settings from strangers, round 2: deep JSON, damaged or stale datasets,
missing extras, keywords an environment does not take. Each gets one sentence
naming what is wrong and exit code 2, never a traceback."""

from __future__ import annotations

import json
import shutil
import sys

import numpy as np
import pytest

import lfbd
from lfbd.cli._main import main
from tests.helpers import one_line_exit_2 as refused

SMALL = ["evaluations=1500", "initial_samples=1000", "batch_size=500"]
DEEP = "[" * 5000 + "]" * 5000  # deeper than Python's parser recurses


@pytest.fixture(scope="module")
def finished(finished_run):
    """The session's finished run: read here, copied where a test changes it."""
    return finished_run


@pytest.fixture(scope="module")
def dataset(finished, tmp_path_factory):
    path = tmp_path_factory.mktemp("dataset") / "archive-dataset.npz"
    assert main(["export", str(finished), "--out", str(path)]) == 0
    return path


@pytest.mark.parametrize("victim", ["encoder.json", "summary.json"])
def test_deeply_nested_json_in_a_run_folder_is_one_sentence(
    finished, tmp_path, capsys, victim
):
    folder = tmp_path / "deep"
    shutil.copytree(finished, folder)
    (folder / victim).write_text(DEEP)
    refused(["analyse", str(folder)], capsys, victim, "nested deeper than 64")


def test_deeply_nested_json_in_an_archive_header_is_one_sentence(
    finished, tmp_path, capsys
):
    folder = tmp_path / "deep-header"
    shutil.copytree(finished, folder)
    with np.load(folder / "archive.npz", allow_pickle=False) as npz:
        arrays = {key: npz[key] for key in npz.files}
    arrays["header"] = np.array(DEEP)
    np.savez(folder / "archive.npz", **arrays)
    refused(["analyse", str(folder)], capsys, "archive.npz", "nested deeper")


def _rewritten(dataset, tmp_path, change):
    with np.load(dataset, allow_pickle=False) as npz:
        arrays = {key: npz[key] for key in npz.files}
    change(arrays)
    path = tmp_path / "changed.npz"
    np.savez(path, **arrays)
    return path


def _drop(key):
    return lambda arrays: arrays.pop(key)


def _set(key, value):
    return lambda arrays: arrays.__setitem__(key, value(arrays))


DAMAGES = {
    "no states": (_drop("states"), "no 'states' array"),
    "no offsets": (_drop("offsets"), "no 'offsets' array"),
    "no header": (_drop("header"), "not an lfbd archive dataset"),
    "deep header": (_set("header", lambda a: np.array(DEEP)), "nested deeper"),
    "header not json": (_set("header", lambda a: np.array("{x")), "not valid JSON"),
    "float offsets": (
        _set("offsets", lambda a: a["offsets"].astype(float)),
        "1-D integer array",
    ),
    "decreasing offsets": (
        _set("offsets", lambda a: a["offsets"][::-1].copy()),
        "without decreasing",
    ),
    "offsets past the states": (
        _set("offsets", lambda a: a["offsets"] * 2),
        "without decreasing",
    ),
    "states of one dimension": (
        _set("states", lambda a: a["states"].ravel()),
        "2-D float array",
    ),
    "rows for other trajectories": (
        _set("reward", lambda a: a["reward"][:-1]),
        "'reward' has",
    ),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_dataset_is_refused_naming_what_is_wrong(dataset, tmp_path, damage):
    from lfbd.views._export import DatasetFileError, load_dataset

    change, needle = DAMAGES[damage]
    path = _rewritten(dataset, tmp_path, change)
    with pytest.raises(DatasetFileError, match=r"changed\.npz") as caught:
        load_dataset(path)
    assert needle in str(caught.value)


@pytest.mark.parametrize(
    "content", [b"", b"PK\x03\x04 truncated zip", b"\x93NUMPY not an npz", b"text"]
)
def test_a_file_that_is_no_zip_is_not_a_dataset(tmp_path, content):
    from lfbd.views._export import DatasetFileError, load_dataset

    path = tmp_path / "bad.npz"
    path.write_bytes(content)
    with pytest.raises(DatasetFileError, match=r"bad\.npz"):
        load_dataset(path)


def test_a_dataset_of_another_archive_is_stale(finished, dataset, tmp_path):
    from lfbd._run import load_run
    from lfbd.views._export import dataset_is_current, write_dataset

    run = load_run(finished)
    assert dataset_is_current(dataset, run, valid_only=False)
    assert not dataset_is_current(dataset, run, valid_only=True)
    other = tmp_path / "other"
    lfbd.run("planning-lower", overrides=[*SMALL, "seed=7"], out=other, progress=False)
    assert not dataset_is_current(dataset, load_run(other), valid_only=False)
    # A dataset from before the digest was written is stale too: rewritten.
    old = _rewritten(
        dataset, tmp_path, lambda a: a.__setitem__("header", _no_digest(a))
    )
    assert not dataset_is_current(old, run, valid_only=False)
    write_dataset(run, old)
    assert dataset_is_current(old, run, valid_only=False)


def _no_digest(arrays):
    header = json.loads(str(arrays["header"]))
    del header["archive_digest"]
    return np.array(json.dumps(header))


def test_minari_export_without_minari_is_one_sentence(
    finished, tmp_path, capsys, monkeypatch
):
    monkeypatch.setitem(sys.modules, "minari", None)  # as if not installed
    out = tmp_path / "minari"
    argv = ["export", str(finished), "--format", "minari", "--out", str(out)]
    refused(argv, capsys, "needs minari", "pip install 'lfbd[minari]'")


def test_an_env_kwarg_the_environment_does_not_take_is_one_sentence(capsys):
    refused(
        [
            "run",
            "planning-multimodal",
            "--set",
            "environment={name: gymnasium, id: CartPole-v1, "
            "env_kwargs: {no_such_key: 1}}",
            "--no-progress",
        ],
        capsys,
        "env_kwargs = ['no_such_key']",
        "'CartPole-v1' does not take them",
    )


def _key_case(case, folder):
    key = folder / "checkpoint.key"
    if case == "a folder":
        key.mkdir(parents=True)
        return "not a regular file"
    if case == "a symbolic link":
        folder.mkdir(parents=True)
        secret = folder.parent / "someone-elses-file"
        secret.write_text("x" * 64)
        key.symlink_to(secret)
        return "symbolic link"
    if case == "readable by others":
        folder.mkdir(parents=True)
        key.write_text("x" * 64)
        key.chmod(0o644)
        return "chmod 600"
    if case == "its folder cannot be made":
        folder.parent.mkdir(exist_ok=True)
        folder.write_text("a file where the key folder goes")
        return "cannot be created"
    raise AssertionError(case)


@pytest.mark.parametrize(
    "case",
    ["a folder", "a symbolic link", "readable by others", "its folder cannot be made"],
)
def test_an_unusable_signing_key_stops_the_run_before_its_search(
    tmp_path, capsys, monkeypatch, case
):
    folder = tmp_path / "config" / "lfbd"
    needle = _key_case(case, folder)
    monkeypatch.setenv("LFBD_CONFIG_DIR", str(folder))
    out = tmp_path / "run"
    args = ["run", "planning-lower", "--out", str(out), "--no-progress"]
    refused(args, capsys, "key that signs checkpoints", needle)
    assert not out.exists()  # refused before anything was computed


def test_a_full_disk_while_plotting_is_one_sentence_naming_the_figure(
    finished, tmp_path, capsys, monkeypatch
):
    import errno

    from matplotlib.figure import Figure

    folder = tmp_path / "full"
    shutil.copytree(finished, folder)
    before = sorted(p.name for p in folder.iterdir())

    def no_space(self, fname, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")  # names no file

    monkeypatch.setattr(Figure, "savefig", no_space)
    refused(["plot", str(folder)], capsys, ".png'", "No space left", "free some space")
    assert sorted(p.name for p in folder.iterdir()) == before  # no temporary file


def test_a_read_only_run_folder_makes_search_one_sentence(
    finished, tmp_path, capsys, monkeypatch
):
    import errno
    from pathlib import Path

    folder = tmp_path / "read-only"
    shutil.copytree(finished, folder)
    mkdir = Path.mkdir

    def read_only(self, *args, **kwargs):  # as on a read-only mount (we are root)
        if self.is_relative_to(folder):
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", read_only)
    refused(
        ["search", str(folder), "--likelihood", "most"],
        capsys,
        "Read-only file system",
        "write elsewhere",
    )


def test_a_name_longer_than_a_folder_name_holds_is_refused(tmp_path, capsys):
    out = tmp_path / "runs"
    refused(
        ["run", "planning-lower", "--set", "name=" + "n" * 300, "--no-progress"],
        capsys,
        "300 bytes long",
        "at most 200 bytes",
    )
    assert not out.exists()


def test_a_long_sweep_label_still_makes_a_folder(tmp_path):
    from lfbd.sweeps._plan import load_sweep, plan

    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(
        "name: long\nbase: planning-lower\nseeds: [0]\n"
        f"cells: [{{label: {'x' * 400}}}, {{label: {'x' * 399}}}]\n"
    )
    first, second = plan(load_sweep(sweep), out=tmp_path / "out")
    assert first.path.parent.name != second.path.parent.name
    assert all(len(run.path.parent.name) <= 200 for run in (first, second))


def test_a_foreign_newest_checkpoint_falls_back_to_your_own(tmp_path, capsys):
    from lfbd.store._checkpoints import list_checkpoints

    out = tmp_path / "run"
    keep = ["checkpoint.every_iterations=1", "checkpoint.keep_after_completion=true"]
    lfbd.run("planning-lower", overrides=[*SMALL, *keep], out=out, progress=False)
    (out / "summary.json").unlink()  # as if stopped after its last checkpoint
    newest, _older, *_ = list_checkpoints(out / "checkpoints")
    line, _, payload = newest.read_bytes().partition(b"\n")
    *head, signature = line.split(b" ")
    forged = (b"0" if signature[:1] != b"0" else b"1") + signature[1:]
    newest.write_bytes(b" ".join([*head, forged]) + b"\n" + payload)
    assert main(["run", "--resume", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert f"{newest} is not signed with your key" in err
    assert "trying the previous checkpoint" in err
    assert lfbd.load_run(out).summary["completed"] is True


def test_a_refused_overwrite_leaves_the_folder_as_it_was(tmp_path, capsys):
    folder = tmp_path / "theirs"
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "config.yaml").write_text("not lfbd's\n")
    (folder / "thesis.tex").write_text("precious\n")
    before = sorted(p.name for p in folder.iterdir())
    args = ["run", "planning-lower", "--out", str(folder), "--overwrite"]
    refused([*args, "--no-progress"], capsys, "did not write")
    assert sorted(p.name for p in folder.iterdir()) == before  # no .lfbd.lock


@pytest.mark.parametrize(
    ("files", "needle"),
    [
        ({"a\x00b": b""}, "not a plain file name"),
        ({"n" * 300: b""}, "not a plain file name"),
        ({"a": b"", "a/b": b""}, "not a plain file name"),
        ({"search": b""}, "Cannot unpack 'search'"),  # a folder there already
        ({"linked/x": b""}, "symbolic link"),
    ],
    ids=["NUL", "long name", "file and folder", "onto a folder", "through a link"],
)
def test_unpacking_a_run_folder_refuses_in_one_sentence(tmp_path, files, needle):
    from lfbd.store._run_folder import RunFolderError
    from lfbd.sweeps._snapshots import unpack_run_folder

    folder = tmp_path / "run"
    (folder / "search").mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    (folder / "linked").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(RunFolderError, match=needle):
        unpack_run_folder(files, folder)
    assert not any((tmp_path / "elsewhere").iterdir())


def test_an_id_needing_a_missing_extra_is_one_sentence(capsys):
    pytest.importorskip("gymnasium")
    if __import__("importlib").util.find_spec("mujoco") is not None:
        pytest.skip("mujoco is installed here")
    refused(
        [
            "run",
            "planning-multimodal",
            "--set",
            "environment={name: gymnasium, id: Reacher-v5}",
            "--no-progress",
        ],
        capsys,
        "'Reacher-v5': gymnasium cannot make it",
        "MuJoCo is not installed",
    )
