"""Every bad input gets one sentence and exit code 2, before any compute."""

from __future__ import annotations

import contextlib
import itertools
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import lfbd
from lfbd.cli._main import main
from lfbd.store._trajectory_files import TrajectoryFileError, load_demos
from tests.helpers import one_line_exit_2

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
        r"demonstration 'arr_1'.*state 7 \(counting from 0\), coordinate 1 is nan",
    ),
    ("dim.npz", write_npz([np.zeros((10, 3))]), "dimension 3, but the environment"),
    ("ragged.npy", write_object_npy([GOOD, GOOD[:5]]), "holds an object array"),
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


# -- cases that used to crash or hang -----------------------------------------------

SMALL_RUN = [
    "--set",
    "evaluations=1000",
    "--set",
    "initial_samples=500",
    "--set",
    "batch_size=500",
    "--no-progress",
]


def test_ray_missing(tmp_path, capsys, monkeypatch):
    import sys

    from lfbd.registry import _plugins as plugins

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails
    real = plugins._installed
    monkeypatch.setattr(
        plugins, "_installed", lambda name: name != "ray" and real(name)
    )
    one_line_exit_2(
        ["run", "planning-lower", "--workers", "2", "--out", str(tmp_path / "r")],
        capsys,
        "needs ray (pip install 'lfbd[ray]'), which is not installed",
    )
    assert not (tmp_path / "r").exists()


@pytest.fixture
def silent_port():
    """A loopback port that accepts connections and never says a word."""
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    server.settimeout(0.2)
    held, stop = [], threading.Event()

    def accept():
        while not stop.is_set():
            with contextlib.suppress(OSError):  # the accept timeout
                held.append(server.accept()[0])

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    stop.set()
    thread.join()
    for connection in held:
        connection.close()
    server.close()


def _free_port() -> int:
    import socket

    with socket.socket() as probe:  # bound, then closed: nobody listens there
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("kind", ["closed", "silent"])
@pytest.mark.slow
def test_an_unreachable_ray_address_gives_up_naming_it(tmp_path, request, kind):
    import subprocess
    import sys
    import time

    port = _free_port() if kind == "closed" else request.getfixturevalue("silent_port")
    start = time.monotonic()
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "lfbd.cli",
            "run",
            "planning-lower",
            *SMALL_RUN,
            "--ray-address",
            f"127.0.0.1:{port}",
            "--set",
            "evaluator.connect_timeout_s=3",
            "--out",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr[-2000:]
    expected = (
        "Cannot reach the Ray cluster at"
        if kind == "closed"
        else "did not answer within 3 s"
    )
    assert f"{expected}" in result.stderr and f"'127.0.0.1:{port}'" in result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.count("\n") == 1, result.stderr  # nothing of Ray's own
    assert time.monotonic() - start < 60
    assert not (tmp_path / "r").exists()


def _alias_bomb(levels: int = 9) -> str:
    """A few hundred bytes that expand to 9**levels values ("billion laughs")."""
    names = [chr(97 + i) for i in range(levels)]
    lines = ["a: &a [x, x, x, x, x, x, x, x, x]"]
    for previous, name in itertools.pairwise(names):
        lines.append(f"{name}: &{name} [{', '.join(['*' + previous] * 9)}]")
    return "\n".join(lines) + "\n"


ALIAS_BOMB = _alias_bomb()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (ALIAS_BOMB, "expands to more than"),
        ("x: " + "[" * 10_000 + "]" * 10_000 + "\n", "nested deeper than 64"),
        ("name: [unclosed\n", "is not valid YAML"),
    ],
    ids=["alias-bomb", "deep-nesting", "invalid"],
)
def test_hostile_yaml_files(tmp_path, capsys, text, message):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    one_line_exit_2(["run", str(path), "--out", str(tmp_path / "r")], capsys, message)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("encoder={name: [x", "--set encoder={name: [x is not valid YAML"),
        ("x=" + "[" * 200 + "]" * 200, "nested deeper than 64"),
        ("~", "a removal is written ~key"),
    ],
)
def test_bad_yaml_inside_set(tmp_path, capsys, override, message):
    one_line_exit_2(
        ["run", "planning-lower", "--set", override, "--out", str(tmp_path / "r")],
        capsys,
        message,
    )


def test_base_naming_a_folder_and_unreadable_files(tmp_path, capsys, monkeypatch):
    (tmp_path / "folder.yaml").mkdir()
    child = tmp_path / "child.yaml"
    child.write_text("base: folder.yaml\n")
    one_line_exit_2(["run", str(child)], capsys, "base 'folder.yaml' is a folder")
    one_line_exit_2(
        ["run", str(tmp_path / "folder.yaml")], capsys, "is a folder, not a YAML file"
    )
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    one_line_exit_2(["run", str(binary)], capsys, "is not a UTF-8 text file")
    locked = tmp_path / "locked.yaml"
    locked.write_text("name: x\n")
    import builtins

    import lfbd.utils._safe_read

    def refuse(file, *args, **kwargs):  # as for a file root cannot read either
        if str(file).endswith("locked.yaml"):
            raise PermissionError(13, "Permission denied")
        return builtins.open(file, *args, **kwargs)

    monkeypatch.setattr(lfbd.utils._safe_read, "open", refuse, raising=False)
    one_line_exit_2(["run", str(locked)], capsys, "cannot be read: Permission denied")


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (
            lambda p: p.joinpath("archive.npz").write_bytes(b"PK\x03\x04trunc"),
            "archive.npz' is damaged",
        ),
        (
            lambda p: p.joinpath("encoder.json").write_bytes(b""),
            "encoder.json' is not valid JSON",
        ),
        (
            lambda p: p.joinpath("encoder.npz").write_bytes(b"PK\x03\x04"),
            "encoder.npz' is missing, damaged or not a plain .npz file",
        ),
        (
            lambda p: p.joinpath("encoder.json").write_text(
                '{"format": 1, "encoder": "gmm-topm", "params": {}, "state": {}}'
            ),
            "does not hold a valid 'gmm-topm' encoder",
        ),
        (
            lambda p: p.joinpath("config.yaml").write_text("name: [x\n"),
            "config.yaml' is not valid YAML",
        ),
        (
            lambda p: p.joinpath("config.yaml").write_text("name: x\n"),
            "config.yaml: required config key",
        ),
        (
            lambda p: p.joinpath("summary.json").write_text("{"),
            "summary.json' is not valid JSON",
        ),
    ],
    ids=[
        "truncated-archive",
        "empty-encoder",
        "damaged-encoder-arrays",
        "foreign-encoder",
        "bad-yaml",
        "bad-config",
        "bad-summary",
    ],
)
def test_a_damaged_run_folder_names_the_file(
    finished_run, tmp_path, capsys, damage, message
):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(finished_run, copy)
    damage(copy)
    one_line_exit_2(["analyse", str(copy)], capsys, message)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("{name: [x", "--constraint is not valid YAML"),
        ("[planning, planning-second-obstacle]", "not a list"),
        (
            "{name: planning-second-obstacle, radius: 3}",
            "constraint.radius is not a parameter",
        ),
        ("{obstacles: 2}", "'name' is missing"),
        ("nowhere", "'nowhere' is neither a registered environment"),
    ],
)
def test_search_constraint_specs(finished_run, capsys, spec, message):
    one_line_exit_2(
        ["search", str(finished_run), "--constraint", spec], capsys, message
    )


def test_search_n_zero_and_euclidean_on_discrete_codes(finished_run, tmp_path, capsys):
    demo = tmp_path / "demo.npy"
    np.save(demo, lfbd.envs.make("planning", demos="lower").demos()[0])
    one_line_exit_2(
        ["search", str(finished_run), "--likelihood", "most", "--n", "0"],
        capsys,
        "--n must be at least 1",
    )
    one_line_exit_2(
        [
            "search",
            str(finished_run),
            "--match-demo",
            str(demo),
            "--distance",
            "euclidean",
        ],
        capsys,
        "codes of encoder 'gmm-topm' are discrete",
    )


def test_a_batch_that_cannot_fit_in_memory_is_refused(tmp_path, capsys):
    one_line_exit_2(
        [
            "run",
            "planning-lower",
            "--set",
            "batch_size=2000000000",
            "--set",
            "evaluations=4000000000",
            "--out",
            str(tmp_path / "r"),
        ],
        capsys,
        "batch_size = 2000000000 needs about",
        "lower batch_size",
    )
    assert not (tmp_path / "r").exists()


def test_negative_seed_and_bad_sigma_are_named_before_any_compute(tmp_path, capsys):
    one_line_exit_2(
        ["run", "planning-lower", "--seed", "-1", "--out", str(tmp_path / "r")],
        capsys,
        "'seed' = -1",
    )
    for sigma in ("0", "-1", ".nan"):
        one_line_exit_2(
            [
                "run",
                "planning-lower",
                "--set",
                f"emitters.0.sigma={sigma}",
                "--out",
                str(tmp_path / "r"),
            ],
            capsys,
            f"--set emitters.0.sigma={sigma}: emitters.0.sigma",
        )
    assert not (tmp_path / "r").exists()


def test_identical_demonstrations_cannot_be_fitted(tmp_path, capsys):
    demos = tmp_path / "flat.npz"
    np.savez(demos, a=np.ones((50, 2)), b=np.ones((50, 2)))
    one_line_exit_2(
        [
            "run",
            "planning-lower",
            "--set",
            f"demos.path={demos}",
            *SMALL_RUN,
            "--out",
            str(tmp_path / "r"),
        ],
        capsys,
        "only 1 distinct ones",
    )
    assert not (tmp_path / "r").exists()
