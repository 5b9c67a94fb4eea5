"""Every reader of a shared file, fed mutated and truncated copies of real files: a
config, a sweep, each file of a run folder, a checkpoint, an exported dataset and
demonstration files. A reader either reads the file or refuses it in one sentence
(what the command line prints with exit code 2); never a traceback, a crash, more
than 10 s or 1 GiB for one file.

The mutator is seeded (``LFBD_FUZZ_SEED``, default 0) and sized to about a minute
(``LFBD_FUZZ_CASES`` cases per file, default 32): a failure names the seed, the file
and the case, and the mutated file is kept under pytest's tmp folder.
"""

from __future__ import annotations

import io
import os
import resource
import shutil
import time
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

import lfbd
from lfbd.cli._main import _is_bad_input, _machine_sentence

SEED = int(os.environ.get("LFBD_FUZZ_SEED", "0"))
CASES = int(os.environ.get("LFBD_FUZZ_CASES", "32"))
SMALL = ["evaluations=1500", "initial_samples=1000", "batch_size=500"]
#: A small CVT centroid cache file: 20 centroids in [-1, 1]^2 from 500 samples.
CACHE_ARGUMENTS = (20, [(-1.0, 1.0), (-1.0, 1.0)], 500, 0)

#: Values a stranger's file might hold where a number or a name is expected.
HOSTILE_TEXT = [
    b"nan",
    b".inf",
    b"-1",
    b"0",
    b"1e400",
    b"99999999999999999999",
    b"[]",
    b"{}",
    b"null",
    b"true",
    b"''",
    b"[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[",
    b"&a [*a, *a]",
    b"\x00",
    b"\xff\xfe",
    b"os:system",
    b"../../escape",
    b"/etc/passwd",
]


def _bytes_mutation(data: bytes, rng: np.random.Generator) -> bytes:
    """One random edit of ``data``: truncation, flipped bytes, an inserted hostile
    or random chunk, a deleted or duplicated range."""
    out = bytearray(data)
    size = max(len(out), 1)
    kind = rng.integers(6)
    at = int(rng.integers(size))
    if kind == 0:
        return bytes(out[:at])
    if kind == 1:
        for index in rng.integers(size, size=int(rng.integers(1, 9))):
            if index < len(out):
                out[index] ^= 1 << int(rng.integers(8))
        return bytes(out)
    if kind == 2:
        chunk = HOSTILE_TEXT[int(rng.integers(len(HOSTILE_TEXT)))]
        return bytes(out[:at] + chunk + out[at:])
    if kind == 3:
        chunk = rng.integers(256, size=int(rng.integers(1, 64)), dtype=np.uint8)
        return bytes(out[:at] + chunk.tobytes() + out[at:])
    end = at + int(rng.integers(1, 256))
    if kind == 4:
        return bytes(out[:at] + out[end:])
    return bytes(out[:end] + out[at:end] + out[end:])


def _text_mutation(data: bytes, rng: np.random.Generator) -> bytes:
    """A YAML / JSON / CSV file with one value, line or byte range changed."""
    lines = data.split(b"\n")
    kind = rng.integers(4)
    index = int(rng.integers(len(lines)))
    if kind == 0:  # a value replaced by a hostile one
        line = lines[index]
        for separator in (b": ", b","):
            if separator in line:
                head, _, _ = line.rpartition(separator)
                hostile = HOSTILE_TEXT[int(rng.integers(len(HOSTILE_TEXT)))]
                lines[index] = head + separator + hostile
                break
        return b"\n".join(lines)
    if kind == 1:
        del lines[index]
        return b"\n".join(lines)
    if kind == 2:
        lines.insert(index, lines[int(rng.integers(len(lines)))])
        return b"\n".join(lines)
    return _bytes_mutation(data, rng)


def _array_mutation(array: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """An array of another shape, dtype or content than the one saved."""
    kind = rng.integers(7)
    if kind == 0 and array.size:
        return array.ravel()
    if kind == 1:
        return np.zeros((0, *array.shape[1:]), dtype=array.dtype)
    if kind == 2 and array.dtype.kind == "f" and array.size:
        out = array.copy()
        out.flat[int(rng.integers(array.size))] = [np.nan, np.inf, -1e300][
            int(rng.integers(3))
        ]
        return out
    if kind == 3:
        return np.repeat(array, 2, axis=0) if array.ndim else array
    if kind == 4:
        return array.astype(np.float32 if array.dtype.kind != "f" else np.int64)
    if kind == 5 and array.dtype.kind in "iu" and array.size:
        out = array.astype(np.int64)
        out.flat[int(rng.integers(array.size))] = [-1, 2**40, 0][int(rng.integers(3))]
        return out
    return np.array("not an array of numbers")


def _npz_mutation(data: bytes, rng: np.random.Generator) -> bytes:
    """An ``.npz`` with one member changed: its array replaced (shape, dtype,
    values), its bytes edited, removed, or the whole file's bytes edited."""
    kind = rng.integers(4)
    if kind == 0:
        return _bytes_mutation(data, rng)
    with zipfile.ZipFile(io.BytesIO(data)) as source:
        members = {info.filename: source.read(info) for info in source.infolist()}
    name = sorted(members)[int(rng.integers(len(members)))]
    if kind == 1:
        array = np.load(io.BytesIO(members[name]), allow_pickle=False)
        if array.dtype.kind == "U" and array.ndim == 0:  # a JSON header
            text = _text_mutation(str(array).encode(), rng)
            mutated = np.array(text.decode("utf-8", "replace"))
        else:
            mutated = _array_mutation(array, rng)
        buffer = io.BytesIO()
        np.save(buffer, mutated, allow_pickle=False)
        members[name] = buffer.getvalue()
    elif kind == 2:
        members[name] = _bytes_mutation(members[name], rng)
    else:
        del members[name]
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as target:
        for member, content in members.items():
            target.writestr(member, content)
    return buffer.getvalue()


def _mutation_for(path: Path) -> Callable[[bytes, np.random.Generator], bytes]:
    if path.suffix == ".npz":
        return _npz_mutation
    if path.suffix in (".yaml", ".json", ".csv"):
        return _text_mutation
    return _bytes_mutation


def _mutants(path: Path, seed: int) -> Iterator[tuple[int, bytes]]:
    rng = np.random.default_rng([seed, *path.name.encode()])
    data, mutate = path.read_bytes(), _mutation_for(path)
    for case in range(CASES):
        yield case, mutate(data, rng)


@pytest.fixture(scope="module")
def sources(tmp_path_factory) -> dict[str, Path]:
    """Real files of each kind: a run folder with a checkpoint, its exported
    dataset, a config, a sweep and demonstration files."""
    root = tmp_path_factory.mktemp("fuzz-sources")
    run = root / "run"
    lfbd.run(
        "planning-lower",
        overrides=[
            *SMALL,
            "checkpoint.every_iterations=1",
            "checkpoint.keep_after_completion=true",
        ],
        out=run,
        progress=False,
    )
    from lfbd.cli._main import main

    assert main(["export", str(run), "--out", str(root / "dataset.npz")]) == 0
    assert main(["search", str(run), "--likelihood", "most", "--n", "5"]) == 0
    from lfbd.archives._centroid_cache import cached_centroids

    os.environ["LFBD_CACHE_DIR"] = str(root / "cache")
    try:
        cached_centroids(*CACHE_ARGUMENTS)
    finally:
        del os.environ["LFBD_CACHE_DIR"]
    (root / "config.yaml").write_text(
        "base: planning-lower\nname: fuzzed\nevaluations: 2000\n"
        "encoder: {name: gmm-topm, m: 2, n_components: 4}\n"
        "archive: {name: grid, resolution: 5}\n"
        "callbacks: [{name: tensorboard, log_dir: tb}]\n"
    )
    (root / "sweep.yaml").write_text(
        "name: fuzzed\nbase: planning-lower\nseeds: [0, 1]\n"
        "metrics: [total_solutions, analysis.coverage.mean]\n"
        "cells: [{label: a, encoder.m: 2}, {label: b, evaluations: 3000}]\n"
    )
    demos = lfbd.load_run(run).demos
    np.savez(root / "demos.npz", *[np.asarray(d) for d in demos])
    np.save(root / "demo.npy", np.asarray(demos[0]))
    np.savetxt(root / "demo.csv", np.asarray(demos[0]), delimiter=",")
    return {"root": root, "run": run}


def _readers(
    sources: dict[str, Path],
) -> dict[str, tuple[Path, Callable[[Path], object]]]:
    """``{label: (the real file, how lfbd reads a copy of it)}``: each reader gets
    the path of the mutated file (a run-folder file is read through its folder)."""
    from lfbd._run import load_run
    from lfbd.archives._centroid_cache import _verified
    from lfbd.config._loading import load_config
    from lfbd.store._archive_file import load_archive
    from lfbd.store._checkpoints import latest_checkpoint
    from lfbd.store._encoder_files import load_encoder
    from lfbd.store._run_files import read_search_results, read_summary
    from lfbd.store._trajectory_files import load_demos, load_trajectory
    from lfbd.sweeps._plan import load_sweep
    from lfbd.views._export import load_dataset

    root, run = sources["root"], sources["run"]
    (checkpoint, *_) = sorted((run / "checkpoints").glob("*.pkl"))

    def in_folder(read: Callable[[Path], object]) -> Callable[[Path], object]:
        return lambda path: read(path.parent)

    quiet = lambda path: latest_checkpoint(path.parent, warn=lambda _: None)  # noqa: E731
    (cache_file,) = (root / "cache" / "cvt-centroids").glob("*.npz")
    n, ranges = CACHE_ARGUMENTS[:2]
    return {
        "config": (root / "config.yaml", load_config),
        "sweep": (root / "sweep.yaml", load_sweep),
        "demos.npz": (root / "demos.npz", load_demos),
        "demo.npy": (root / "demo.npy", load_trajectory),
        "demo.csv": (root / "demo.csv", load_trajectory),
        "dataset": (root / "dataset.npz", load_dataset),
        "archive.npz": (run / "archive.npz", load_archive),
        "encoder.json": (run / "encoder.json", in_folder(load_encoder)),
        "encoder.npz": (run / "encoder.npz", in_folder(load_encoder)),
        "summary.json": (run / "summary.json", in_folder(read_summary)),
        "run config.yaml": (run / "config.yaml", in_folder(load_run)),
        "run demos.npz": (run / "demos.npz", in_folder(load_run)),
        "run metrics.csv": (run / "metrics.csv", in_folder(load_run)),
        "run summary.json": (run / "summary.json", in_folder(load_run)),
        "checkpoint": (checkpoint, quiet),
        "search csv": (
            run / "search" / "likelihood-most.csv",
            lambda path: read_search_results(path, 10**6),
        ),
        "cache file": (cache_file, lambda path: _verified(path, n, ranges)),
    }


READERS = [
    "config",
    "sweep",
    "demos.npz",
    "demo.npy",
    "demo.csv",
    "dataset",
    "archive.npz",
    "encoder.json",
    "encoder.npz",
    "summary.json",
    "run config.yaml",
    "run demos.npz",
    "run metrics.csv",
    "run summary.json",
    "checkpoint",
    "search csv",
    "cache file",
]


@pytest.mark.parametrize("label", READERS)
def test_a_mutated_file_is_read_or_refused_in_one_sentence(sources, tmp_path, label):
    real, read = _readers(sources)[label]
    # The reader sees a copy of the file's own folder (a run folder's file is read
    # through the folder); the mutated copy replaces the file there.
    folder = tmp_path / "copy"
    shutil.copytree(real.parent, folder)
    target = folder / real.relative_to(real.parent)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    failures = []
    for case, data in _mutants(real, SEED):
        target.write_bytes(data)
        start = time.perf_counter()
        try:
            read(target)
        except Exception as error:  # what the command line would say
            sentence = _machine_sentence(error) or str(error)
            if not (_is_bad_input(error) or _machine_sentence(error)):
                failures.append((case, data, f"{type(error).__name__}: {error}"))
            elif not sentence.strip() or "\n" in sentence.strip():
                failures.append((case, data, f"not one sentence: {sentence!r}"))
        elapsed = time.perf_counter() - start
        if elapsed > 10:
            failures.append((case, data, f"took {elapsed:.1f} s"))
    for case, data, _ in failures:  # kept for the one who fixes them
        (tmp_path / f"case-{case}{real.suffix}").write_bytes(data)
    assert not failures, f"seed {SEED}, {label}, kept in {tmp_path}: " + "; ".join(
        f"case {case}: {what}" for case, _, what in failures
    )
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - peak
    assert grown < 2**30, (
        f"seed {SEED}, {label}: peak memory grew {grown / 2**30:.1f} GiB"
    )
    target.write_bytes(real.read_bytes())
