"""Every bad input gets one sentence and exit code 2, before any compute."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import lfbd
from lfbd.cli import main
from lfbd.trajectory_files import TrajectoryFileError, load_demos

TINY = [
    "--set",
    "evaluations=600",
    "--set",
    "initial_samples=300",
    "--set",
    "batch_size=300",
    "--no-progress",
]


def demo_file(tmp_path, name, writer):
    path = tmp_path / name
    writer(path)
    return path


def write_npz(arrays):
    return lambda path: np.savez(path, *arrays)


def write_object_npy(arrays):
    def write(path):
        holder = np.empty(len(arrays), dtype=object)
        for i, a in enumerate(arrays):
            holder[i] = a
        np.save(path, holder, allow_pickle=True)

    return write


GOOD = np.column_stack([np.linspace(-4, 4, 30), np.sin(np.linspace(0, 3, 30))])
NAN = GOOD.copy()
NAN[7, 1] = np.nan

BAD_DEMOS = [
    ("empty.npz", lambda p: p.write_bytes(b""), "the file is empty"),
    (
        "nan.npz",
        write_npz([GOOD, NAN]),
        "demonstration 'arr_1'.*state 7, entry 1 is nan",
    ),
    ("dim.npz", write_npz([np.zeros((10, 3))]), "dimension 3, but the environment"),
    ("ragged.npy", write_object_npy([GOOD, np.zeros((10, 3))]), "demonstration '1'"),
    ("short.npz", write_npz([GOOD, GOOD[:1]]), "at least 2 states, got 1"),
    ("none.npz", write_npz([]), "holds no demonstrations"),
    ("flat.npy", lambda p: np.save(p, np.zeros(5)), r"expected an \(n, T, d\) array"),
    ("junk.npy", lambda p: p.write_bytes(b"not numpy at all"), "cannot be read"),
]


@pytest.mark.parametrize(
    ("name", "writer", "message"), BAD_DEMOS, ids=[b[0] for b in BAD_DEMOS]
)
def test_bad_demo_files(tmp_path, capsys, name, writer, message):
    path = demo_file(tmp_path, name, writer)
    out = tmp_path / "run"
    code = main(
        [
            "run",
            "planning-multimodal",
            "--set",
            f"demos.path={path}",
            *TINY,
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("lfbd: error: ") and "Traceback" not in err
    assert str(path) in err
    assert re.search(message, err), err
    assert not out.exists()  # nothing was computed or written


BAD_CONFIGS = [
    (
        ["--set", "evaluatons=5"],
        "unknown config key 'evaluatons'. Did you mean 'evaluations'",
    ),
    (["--set", "encoder.m=six"], "encoder.m = 'six': Input should be a valid integer"),
    (["--set", "encoder.m=30"], "m=30 exceeds the number of mixture components K=20"),
    (
        ["--set", "evaluations=-10"],
        "'evaluations' = -10: Input should be greater than 0",
    ),
    (["--set", "initial_samples=-1"], "'initial_samples' = -1"),
    (["--set", "environment.param_range=[5, -5]"], "param_range low must be < high"),
    (
        ["--set", "environment.workspace=[[5, -5], [0, 1]]"],
        "workspace low must be < high",
    ),
    (
        ["--set", "encoder.name=gmm-frequency", "--set", "encoder.m=null"],
        "encoder.m is not a parameter of encoder 'gmm-frequency'",
    ),
    (["--set", "archive.name=grid"], "would pre-allocate 8.58e+07 cells"),
    (["--set", "archive.name=hashd"], "Unknown archive 'hashd'. Did you mean 'hashed'"),
    (["--set", "environment.name=planing"], "Did you mean 'planning'"),
    (["--set", "emitters.0.name=gaus"], "Unknown emitter 'gaus'"),
    (["--set", "checkpoint.every_iteration=5"], "Did you mean 'every_iterations'"),
    (["--set", "checkpoint.every_iterations=0"], "greater than 0"),
    (["--set", "demos.pth=x"], "Did you mean 'path'"),
]


@pytest.mark.parametrize(
    ("args", "message"), BAD_CONFIGS, ids=[a[-1] for a, _ in BAD_CONFIGS]
)
def test_bad_configs(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    code = main(["run", "planning-multimodal", *TINY, *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_an_archive_that_cannot_hold_continuous_codes(tmp_path):
    config = lfbd.load_config("planning-multimodal").to_dict()
    config["encoder"] = {"name": "gmm-frequency", "n_components": 5}
    with pytest.raises(ValueError, match="'hashed' archive needs discrete codes"):
        lfbd.run(config, out=tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()


def test_own_demos_of_different_lengths_are_used_and_kept(tmp_path):
    folder = tmp_path / "demos"
    folder.mkdir()
    env = lfbd.envs.PlanningEnvironment(demo_seed=7)
    demos = env.demos()
    for i, d in enumerate(demos):
        states = d[:: 1 + i % 3]  # 50, 25 or 17 states
        np.savetxt(
            folder / f"demo{i:02d}.csv",
            states,
            delimiter=",",
            header="x,y",
            comments="",
        )
    out = tmp_path / "run"
    result = lfbd.run(
        "planning-multimodal",
        overrides=["evaluations=1000", "initial_samples=500", f"demos.path={folder}"],
        out=out,
        progress=False,
    )
    assert len(result.demos) == 28
    assert sorted(set(result.demos.lengths)) == [17, 25, 50]
    loaded = lfbd.load_run(out)
    np.testing.assert_array_equal(loaded.demos.states, result.demos.states)


ARRAYS = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.float32, np.int64, np.bool_]),
    shape=hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=6),
)


@settings(
    max_examples=80,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    kind=st.sampled_from(["npy", "npz", "csv", "bytes-npy", "bytes-npz"]),
    arrays=st.lists(ARRAYS, min_size=0, max_size=3),
    raw=st.binary(max_size=200),
)
def test_generated_demo_files_only_raise_the_documented_error(
    tmp_path, kind, arrays, raw
):
    path = tmp_path / f"demos.{kind.split('-')[-1]}"
    if kind == "npy":
        np.save(path, arrays[0] if arrays else np.zeros(0))
    elif kind == "npz":
        np.savez(path, *arrays)
    else:  # arbitrary bytes under a known extension
        path.write_bytes(raw)
    try:
        demos = load_demos(path, 2)
    except TrajectoryFileError:
        return
    for states in demos:
        assert states.ndim == 2 and states.shape[1] == 2 and len(states) >= 2
        assert np.isfinite(states).all()
