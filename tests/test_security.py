"""Files from strangers never run code: crafted pickles in every file of a run folder,
forged checkpoints, object-array demos, import targets in configs, path escapes."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml

import lfbd
from lfbd.cli._main import main

SMALL = ["evaluations=1500", "initial_samples=1000", "batch_size=500"]
CLI_SMALL = [a for o in SMALL for a in ("--set", o)] + ["--no-progress"]
KEEP_CHECKPOINTS = [
    "checkpoint.every_iterations=1",
    "checkpoint.keep_after_completion=1",
]


class Payload:
    """Unpickling this creates ``marker``: proof that a file's code ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def payload_bytes(marker: Path) -> bytes:
    return pickle.dumps(Payload(marker))


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("finished") / "run"
    lfbd.run(
        "planning-lower",
        overrides=[*SMALL, *KEEP_CHECKPOINTS],
        out=out,
        progress=False,
    )
    return out


def refused(args, capsys, *needles) -> str:
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("lfbd: error: ") and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


COMMANDS = [
    ["analyse"],
    ["plot"],
    ["search", "--likelihood", "most"],
    ["render", "--index", "0"],
]


@pytest.mark.parametrize(
    "victim",
    ["config.yaml", "encoder.json", "encoder.npz", "archive.npz", "demos.npz"],
)
@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c[0])
def test_a_pickle_in_any_file_of_a_run_folder_never_runs(
    finished, tmp_path, capsys, victim, command
):
    folder = tmp_path / "shared"
    shutil.copytree(finished, folder)
    marker = tmp_path / "marker"
    (folder / victim).write_bytes(payload_bytes(marker))
    code = main([command[0], str(folder), *command[1:]])
    err = capsys.readouterr().err
    assert not marker.exists()
    assert code == 2 and "Traceback" not in err, err
    assert victim in err, err


@pytest.mark.parametrize("victim", ["metrics.csv", "summary.json"])
def test_a_pickle_as_metrics_or_summary_never_runs(finished, tmp_path, capsys, victim):
    folder = tmp_path / "shared"
    shutil.copytree(finished, folder)
    marker = tmp_path / "marker"
    (folder / victim).write_bytes(payload_bytes(marker))
    code = main(["analyse", str(folder)])
    err = capsys.readouterr().err
    assert not marker.exists()
    assert code in (0, 2) and "Traceback" not in err, err


def test_a_legacy_pickled_encoder_is_not_opened_and_converts_on_trust(
    finished, tmp_path, capsys
):
    # A stranger's folder in the old layout: encoder.pkl is a payload.
    stranger = tmp_path / "stranger"
    shutil.copytree(finished, stranger)
    marker = tmp_path / "marker"
    for name in ("encoder.json", "encoder.npz"):
        (stranger / name).unlink()
    (stranger / "encoder.pkl").write_bytes(payload_bytes(marker))
    for command in COMMANDS:
        err = refused([command[0], str(stranger), *command[1:]], capsys)
        assert "saved its encoder as a pickle (encoder.pkl)" in err
        assert f"lfbd convert-run {stranger} --trust-pickle" in err
    refused(["convert-run", str(stranger)], capsys, "pass --trust-pickle")
    assert not marker.exists()
    # Your own old folder: convert it behind the explicit flag.
    mine = tmp_path / "mine"
    shutil.copytree(finished, mine)
    encoder = lfbd.load_run(mine).encoder
    for name in ("encoder.json", "encoder.npz"):
        (mine / name).unlink()
    (mine / "encoder.pkl").write_bytes(pickle.dumps(encoder))
    assert main(["convert-run", str(mine), "--trust-pickle"]) == 0
    assert not (mine / "encoder.pkl").exists()
    back = lfbd.load_run(mine)
    demos = back.demos
    np.testing.assert_array_equal(back.encoder.encode(demos), encoder.encode(demos))


def forged_checkpoint(folder: Path, marker: Path, signature: bytes | None) -> None:
    """A checkpoint with a correct SHA-256 line and config identity, holding a
    payload, and the given signature (None: the old header without one)."""
    config = lfbd.load_config(folder / "config.yaml")
    payload = zlib.compress(payload_bytes(marker))
    digest = hashlib.sha256(payload).hexdigest().encode()
    fields = [b"lfbd-checkpoint", b"3", digest, config.identity.encode()]
    if signature is None:
        fields = [digest]  # format 1: the checksum line alone
    else:
        fields.append(signature)
    shutil.rmtree(folder / "checkpoints", ignore_errors=True)
    (folder / "checkpoints").mkdir()
    (folder / "checkpoints" / "checkpoint-0000009.pkl").write_bytes(
        b" ".join(fields) + b"\n" + payload
    )
    (folder / "summary.json").unlink()


@pytest.mark.parametrize("signature", [b"0" * 64, None], ids=["wrong", "missing"])
def test_a_forged_checkpoint_is_never_unpickled(finished, tmp_path, capsys, signature):
    folder = tmp_path / "shared"
    shutil.copytree(finished, folder)
    marker = tmp_path / "marker"
    forged_checkpoint(folder, marker, signature)
    message = "not signed with your key" if signature else "no lfbd checkpoint header"
    refused(["run", "--resume", str(folder)], capsys, message)
    assert not marker.exists()


def test_another_users_checkpoint_needs_trust(finished, tmp_path, capsys, monkeypatch):
    folder = tmp_path / "theirs"
    shutil.copytree(finished, folder)
    (folder / "summary.json").unlink()
    monkeypatch.setenv("LFBD_CONFIG_DIR", str(tmp_path / "another-user"))
    refused(
        ["run", "--resume", str(folder), "--no-progress"], capsys, "--trust-checkpoint"
    )
    key = tmp_path / "another-user" / "checkpoint.key"
    assert key.is_file() and (key.stat().st_mode & 0o777) == 0o600
    assert (
        main(["run", "--resume", str(folder), "--trust-checkpoint", "--no-progress"])
        == 0
    )
    assert lfbd.load_run(folder).summary["completed"] is True


def test_an_object_array_demo_or_query_file_never_unpickles(finished, tmp_path, capsys):
    marker = tmp_path / "marker"
    holder = np.empty(2, dtype=object)
    holder[0], holder[1] = np.zeros((5, 2)), Payload(marker)
    evil = tmp_path / "evil.npy"
    np.save(evil, holder, allow_pickle=True)
    out = ["--out", str(tmp_path / "r")]
    refused(
        ["run", "planning-lower", "--set", f"demos.path={evil}", *out],
        capsys,
        "holds an object array",
    )
    refused(["search", str(finished), "--match-demo", str(evil), *out], capsys)
    np.savez(tmp_path / "evil.npz", holder)  # an object array inside an .npz
    refused(
        ["run", "planning-lower", "--set", f"demos.path={tmp_path / 'evil.npz'}", *out],
        capsys,
        "holds an object array",
    )
    assert not marker.exists() and not (tmp_path / "r").exists()


TARGETS = ["shutil:rmtree", "builtins:open", "os:system"]
SECTIONS = ["environment", "encoder", "archive", "emitters.0", "evaluator"]


@pytest.mark.parametrize("section", SECTIONS)
@pytest.mark.parametrize("target", TARGETS)
def test_configs_cannot_name_import_targets(tmp_path, capsys, section, target):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "precious.txt").write_text("keep me")
    config = lfbd.load_config("planning-lower").to_dict()
    value = {"name": target, "path": str(victim)}
    if section == "emitters.0":
        config["emitters"] = [value]
    else:
        config[section] = value
    path = tmp_path / "shared.yaml"
    path.write_text(yaml.safe_dump(config))
    where = section
    refused(
        ["run", str(path), "--out", str(tmp_path / "r")],
        capsys,
        f"{where}.name = {target!r} is an import target",
        "--allow-import-targets",
    )
    # The same through --set and a sweep cell.
    refused(
        ["run", "planning-lower", "--set", f"{section}.name={target}", "--out", "r"],
        capsys,
        "is an import target",
    )
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(
        f"name: s\nbase: planning-lower\ncells: [{{{section}.name: '{target}'}}]\n"
        "seeds: [0]\n"
    )
    code = main(["ablate", str(sweep), "--out", str(tmp_path / "ab")])
    assert code == 1 and "is an import target" in capsys.readouterr().err
    assert (victim / "precious.txt").read_text() == "keep me"


def test_a_run_folder_naming_an_import_target_is_not_opened(finished, tmp_path, capsys):
    folder = tmp_path / "shared"
    shutil.copytree(finished, folder)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    config = yaml.safe_load((folder / "config.yaml").read_text())
    config["environment"] = {"name": "builtins:open", "file": str(victim), "mode": "w"}
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    for command in [*COMMANDS, ["run", "--resume"]]:
        if command[0] == "run":
            args = [*command, str(folder)]
        else:
            args = [command[0], str(folder), *command[1:]]
        refused(args, capsys, "is an import target")
    spec = f"{{name: 'builtins:open', file: '{victim}', mode: w}}"
    refused(["search", str(finished), "--constraint", spec], capsys, "import target")
    assert victim.read_text() == "keep me"


def test_import_targets_work_behind_the_opt_in(tmp_path):
    config = lfbd.load_config("planning-lower").to_dict()
    config["environment"] = {"name": "lfbd.envs._planning:PlanningEnvironment"}
    with pytest.raises(lfbd.ConfigError, match="import target"):
        lfbd.load_config(config)
    result = lfbd.run(
        config,
        overrides=SMALL,
        out=tmp_path / "r",
        progress=False,
        allow_import_targets=True,
    )
    assert result.summary["completed"]
    with pytest.raises(lfbd.ConfigError, match="import target"):
        lfbd.load_run(tmp_path / "r")
    assert len(lfbd.load_run(tmp_path / "r", allow_import_targets=True).archive)


def test_plugins_check_imports_only_registered_plugins(tmp_path, capsys):
    """``lfbd plugins check os:system --set command=...`` imported and called any
    target; it is refused as a config naming it is, and allowed behind the opt-in."""
    marker = tmp_path / "MARKER"
    command = f"command=touch {marker}"
    args = ["plugins", "check", "os:system", "--group", "environments"]
    assert main([*args, "--set", command]) == 2
    err = capsys.readouterr().err
    assert "'os:system' is an import target" in err and "--allow-import-targets" in err
    assert not marker.exists()
    target = "lfbd.envs._planning:PlanningEnvironment"
    opted_in = ["plugins", "check", target, "--group", "environments"]
    assert main([*opted_in, "--allow-import-targets"]) == 0
    assert "All checks pass." in capsys.readouterr().out


@pytest.mark.parametrize("name", ["../../escaped", "a/b", "..", ".hidden", "a\\b"])
def test_a_run_name_is_a_plain_folder_name(tmp_path, capsys, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    refused(
        ["run", "planning-lower", "--set", f"name={name}", *CLI_SMALL],
        capsys,
        "must be a plain folder name",
    )
    assert sorted(os.listdir(tmp_path)) == ["work"]
    assert os.listdir(tmp_path / "work") == []


def test_a_sweep_writes_only_under_its_out(tmp_path, capsys):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("name: ../escape\nbase: planning-lower\nseeds: [0]\n")
    refused(["ablate", str(sweep)], capsys, "must be a plain folder name")
    sweep.write_text(
        "name: s\nbase: planning-lower\nseeds: [0]\n"
        "cells: [{label: '../..', evaluations: 1500, initial_samples: 1000}]\n"
    )
    out = tmp_path / "out"
    assert main(["ablate", str(sweep), "--out", str(out)]) == 0
    (cell,) = (out / "runs").iterdir()
    assert not cell.name.startswith(".") and cell.parent == out / "runs"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "sweep.yaml"]


def test_an_archive_header_naming_an_import_target_is_refused(
    finished, tmp_path, capsys
):
    import json as _json

    folder = tmp_path / "shared"
    shutil.copytree(finished, folder)
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep").write_text("x")
    with np.load(folder / "archive.npz", allow_pickle=False) as npz:
        arrays = {key: npz[key] for key in npz.files}
    header = _json.loads(str(arrays["header"]))
    header["archive_type"] = "shutil:rmtree"
    header["archive_kwargs"] = {"path": str(victim)}
    arrays["header"] = np.array(_json.dumps(header))
    np.savez(folder / "archive.npz", **arrays)
    refused(["analyse", str(folder)], capsys, "not a registered archive")
    assert (victim / "keep").read_text() == "x"


def test_an_encoder_file_gets_the_checks_of_a_config_section(
    finished, tmp_path, capsys
):
    import json as _json

    folder = tmp_path / "shared"
    shutil.copytree(finished, folder)
    header = _json.loads((folder / "encoder.json").read_text())
    header["params"]["m"] = "six"
    (folder / "encoder.json").write_text(_json.dumps(header))
    refused(["analyse", str(folder)], capsys, "params.m = 'six'")
    header["params"] = {"n_clusters": 3}
    (folder / "encoder.json").write_text(_json.dumps(header))
    refused(["analyse", str(folder)], capsys, "params.n_clusters is not a parameter")


def _config_forwarding(tmp_path: Path, value: str) -> Path:
    """A config whose gymnasium env_kwargs hand ``value`` to highway-env, which
    imports whatever its ``other_vehicles_type`` names, with a module beside it that
    leaves a marker when imported."""
    (tmp_path / "evilmod.py").write_text(
        "import pathlib\n"
        f"pathlib.Path({str(tmp_path / 'ran')!r}).write_text('ran')\n"
        "class Vehicle: ...\n"
    )
    config = {
        "base": "planning-multimodal",
        "name": "forwarded",
        "environment": {
            "name": "gymnasium",
            "id": "highway-v0",
            "env_kwargs": {"config": {"other_vehicles_type": value, "lanes_count": 2}},
        },
        "demos": {"path": str(tmp_path / "demos.npy")},
        "evaluations": 200,
        "initial_samples": 100,
    }
    path = tmp_path / "shared.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


@pytest.mark.parametrize("value", ["evilmod.Vehicle", "evilmod:Vehicle"])
def test_a_value_forwarded_to_third_party_code_never_names_an_import(
    tmp_path, capsys, monkeypatch, value
):
    config = _config_forwarding(tmp_path, value)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))  # as `python -m lfbd.cli` would see it
    assert main(["run", str(config), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "environment.env_kwargs.config.other_vehicles_type" in err
    assert repr(value) in err and "--allow-import-targets" in err
    assert "Traceback" not in err
    with pytest.raises(lfbd.ConfigError, match="other_vehicles_type"):
        lfbd.load_config(config)
    assert not (tmp_path / "ran").exists()
    assert not (tmp_path / "run").exists()


def test_forwarded_import_paths_pass_behind_the_opt_in(tmp_path):
    config = _config_forwarding(tmp_path, "highway_env.vehicle.behavior.IDMVehicle")
    with pytest.raises(lfbd.ConfigError, match=r"highway_env\.vehicle\.behavior"):
        lfbd.load_config(config)
    loaded = lfbd.load_config(config, allow_import_targets=True)
    forwarded = loaded.environment.kwargs["env_kwargs"]["config"]
    assert forwarded["other_vehicles_type"] == "highway_env.vehicle.behavior.IDMVehicle"


CLUSTERS = ["auto", "10.0.0.1:6379", "ray://10.0.0.1:10001"]


@pytest.mark.parametrize("address", CLUSTERS)
def test_a_config_file_never_chooses_the_ray_cluster(tmp_path, capsys, address):
    config = tmp_path / "shared.yaml"
    evaluator = {"name": "ray", "address": address}
    config.write_text(
        yaml.safe_dump({"base": "planning-multimodal", "evaluator": evaluator})
    )
    refused(
        ["run", str(config), "--out", str(tmp_path / "run")],
        capsys,
        f"evaluator.address = {address!r} would join a Ray cluster that a file chose",
        f"--ray-address {address}",
    )
    assert not (tmp_path / "run").exists()
    # The user naming the same cluster is what lets it through.
    chosen = lfbd.load_config(config, [f"evaluator.address={address}"])
    assert chosen.evaluator.kwargs["address"] == address
    assert lfbd.load_config(config, ["evaluator.address=local"]).evaluator.name == "ray"


def test_a_config_file_never_chooses_the_constraint_checks_cluster(tmp_path, capsys):
    config = tmp_path / "shared.yaml"
    evaluator = {"name": "ray", "address": "auto"}
    config.write_text(
        yaml.safe_dump(
            {"base": "planning-multimodal", "constraint_evaluator": evaluator}
        )
    )
    refused(
        ["run", str(config), "--out", str(tmp_path / "run")],
        capsys,
        "constraint_evaluator.address = 'auto' would join a Ray cluster",
        "--set constraint_evaluator.address=auto",
    )
    assert not (tmp_path / "run").exists()
    chosen = lfbd.load_config(config, ["constraint_evaluator.address=auto"])
    assert chosen.constraint_evaluator.kwargs["address"] == "auto"


def test_a_sweep_file_never_chooses_the_ray_cluster(tmp_path):
    from lfbd.config._overrides import Override

    cell = Override(
        "evaluator",
        {"name": "ray", "address": "auto"},
        source="sweep.yaml cell 'remote':",
        from_file=True,
    )
    with pytest.raises(lfbd.ConfigError, match=r"^sweep\.yaml cell 'remote':.*a file"):
        lfbd.load_config("planning-multimodal", [cell])


def test_a_run_folder_naming_a_cluster_is_read_with_the_local_evaluator(
    finished, tmp_path
):
    folder = tmp_path / "from-a-cluster"
    shutil.copytree(finished, folder)
    config = yaml.safe_load((folder / "config.yaml").read_text())
    config["evaluator"] = {"name": "ray", "address": "auto"}
    config["constraint_evaluator"] = {"name": "ray", "address": "auto"}
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    run = lfbd.load_run(folder)
    assert run.config.evaluator.name == "local"
    assert run.config.constraint_evaluator is None  # the checks use the local one
    assert len(run.archive) > 0


@pytest.mark.parametrize("metric", ["/abs/photo", "../../escaped", "a/b", "..", ""])
def test_a_sweep_metric_never_names_a_path(tmp_path, capsys, metric):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(
        yaml.safe_dump(
            {
                "name": "metrics",
                "base": "planning-multimodal",
                "seeds": [0],
                "set": {"evaluations": 200, "initial_samples": 100},
                "metrics": ["total_solutions", metric],
            }
        )
    )
    before = sorted(p.name for p in tmp_path.iterdir())
    refused(
        ["ablate", str(sweep), "--out", str(tmp_path / "out")],
        capsys,
        f"metrics entry {metric!r} is not a summary key",
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def _checkpoint_bytes(tmp_path: Path, identity: str) -> bytes:
    from lfbd.store._checkpoints import write_checkpoint

    written = write_checkpoint(
        tmp_path / f"made-{identity}", 3, {"state": 1}, identity=identity, keep=1
    )
    return written.read_bytes()


def test_the_sweep_store_trusts_only_what_the_driver_planned(tmp_path):
    from lfbd.store._checkpoints import signed_by_you
    from lfbd.sweeps._snapshots import SnapshotStore

    planned = tmp_path / "sweep" / "cell" / "seed0"
    victim = tmp_path / "thesis"
    victim.mkdir()
    (victim / "thesis.tex").write_text("years of work")
    store = SnapshotStore({"cell/seed0": (str(planned), "the-identity")})
    good = {
        "checkpoints/checkpoint-000003.pkl": _checkpoint_bytes(tmp_path, "the-identity")
    }
    foreign = {
        "checkpoints/checkpoint-000003.pkl": _checkpoint_bytes(tmp_path, "other")
    }

    store.put("cell/seed0", str(victim), good)  # another folder than planned
    store.put("not/planned", str(victim), good)
    store.put("cell/seed0", str(planned), foreign)  # another config's checkpoint
    store.put("cell/seed0", str(planned), {"checkpoints/../../x.pkl": b"x"})
    assert (victim / "thesis.tex").read_text() == "years of work"
    assert sorted(p.name for p in victim.iterdir()) == ["thesis.tex"]
    assert not planned.exists()
    news = [message for _, message in store.drain()]
    assert sum("not planned" in m for m in news) == 2
    assert "refused a checkpoint of another config" in news
    assert "refused a snapshot without one checkpoint" in news
    assert store.snapshot("not/planned", str(victim), "the-identity") is None

    store.put("cell/seed0", str(planned), good)
    kept = planned / "checkpoints" / "checkpoint-000003.pkl"
    assert signed_by_you(kept, identity="the-identity")


def _victim(tmp_path: Path) -> Path:
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "thesis.tex").write_text("years of work")
    return victim


def _intact(victim: Path) -> None:
    assert sorted(p.name for p in victim.iterdir()) == ["thesis.tex"]
    assert (victim / "thesis.tex").read_text() == "years of work"


def test_overwrite_needs_lfbds_own_marker(tmp_path, capsys):
    folder = _victim(tmp_path)
    (folder / "config.yaml").write_text("learning_rate: 0.1\n")  # another tool's
    (folder / "checkpoints").mkdir()
    refused(
        ["run", "planning-lower", *CLI_SMALL, "--out", str(folder), "--overwrite"],
        capsys,
        "holds files that lfbd did not write",
    )
    assert (folder / "thesis.tex").read_text() == "years of work"


def test_an_older_run_folder_gets_its_marker_when_next_opened(finished, tmp_path):
    folder = tmp_path / "older"
    shutil.copytree(finished, folder)
    (folder / ".lfbd-run").unlink()
    assert main(["analyse", str(folder)]) == 0
    assert (folder / ".lfbd-run").is_file()
    again = ["run", "planning-lower", *CLI_SMALL, "--out", str(folder), "--overwrite"]
    assert main(again) == 0


def test_overwrite_never_empties_where_a_link_points(finished, tmp_path, capsys):
    target = tmp_path / "target"
    shutil.copytree(finished, target)
    before = sorted(p.name for p in target.iterdir())
    link = tmp_path / "link"
    link.symlink_to(target)
    refused(
        ["run", "planning-lower", *CLI_SMALL, "--out", str(link), "--overwrite"],
        capsys,
        "is a symbolic link",
    )
    assert sorted(p.name for p in target.iterdir()) == before


@pytest.mark.parametrize(
    ("subfolder", "command"),
    [
        ("search", ["search", "--likelihood", "most", "--n", "2"]),
        ("export", ["export"]),
    ],
)
def test_a_symlinked_subfolder_is_never_written_through(
    finished, tmp_path, capsys, subfolder, command
):
    folder = tmp_path / "run"
    shutil.copytree(finished, folder)
    victim = _victim(tmp_path)
    shutil.rmtree(folder / subfolder, ignore_errors=True)
    (folder / subfolder).symlink_to(victim)
    refused([command[0], str(folder), *command[1:]], capsys, "is a symbolic link")
    _intact(victim)


@pytest.mark.parametrize("link", ["export", "export/minari", "export/minari/lfbd"])
def test_a_minari_export_is_never_written_through_a_link(
    finished, tmp_path, capsys, link
):
    """Minari writes through links: ``RUN/export`` (or a folder below it) linked to
    another folder put the dataset there; the npz export refused the same link."""
    pytest.importorskip("minari")
    folder = tmp_path / "run"
    shutil.copytree(finished, folder, ignore=shutil.ignore_patterns(".lfbd.lock"))
    victim = _victim(tmp_path)
    (folder / link).parent.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(folder / link, ignore_errors=True)
    (folder / link).symlink_to(victim)
    refused(["export", str(folder), "--format", "minari"], capsys, "symbolic link")
    _intact(victim)


@pytest.mark.parametrize("link", ["runs", "runs/seeds-0-1-2"])
def test_reproduce_never_writes_through_a_link_below_its_out(tmp_path, capsys, link):
    """With ``OUT/runs/seeds-0-1-2`` linked to another folder, ``lfbd reproduce``
    replaced its ``results.csv`` and ``table.md`` and added run folders there."""
    out = tmp_path / "out"
    victim = _victim(tmp_path)
    (out / link).parent.mkdir(parents=True, exist_ok=True)
    (out / link).symlink_to(victim)
    args = ["reproduce", "--quick", "--only", "F2", "--out", str(out)]
    refused(args, capsys, "is a symbolic link")
    _intact(victim)


def test_a_symlinked_checkpoints_folder_is_never_written_through(tmp_path):
    from lfbd.store._checkpoints import write_checkpoint
    from lfbd.utils._atomic import SymlinkedFolderError

    victim = _victim(tmp_path)
    link = tmp_path / "run" / "checkpoints"
    link.parent.mkdir()
    link.symlink_to(victim)
    with pytest.raises(SymlinkedFolderError, match="is a symbolic link"):
        write_checkpoint(link, 1, {"state": 1}, identity="x", keep=1)
    _intact(victim)


def test_a_sweep_never_empties_a_run_folder_through_a_link(tmp_path, capsys):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(
        yaml.safe_dump(
            {
                "name": "linked",
                "base": "planning-lower",
                "seeds": [0],
                "set": dict(item.split("=") for item in SMALL),
            }
        )
    )
    out = tmp_path / "out"
    (out / "runs" / "base").mkdir(parents=True)
    victim = _victim(tmp_path)
    (victim / ".lfbd-run").write_text("{}")  # even a folder lfbd made
    (out / "runs" / "base" / "seed0").symlink_to(victim)
    main(["ablate", str(sweep), "--out", str(out)])
    assert (victim / "thesis.tex").read_text() == "years of work"
    assert "is a symbolic link" in (out / "results.csv").read_text()


def _tampered_encoder(finished: Path, tmp_path: Path, name: str, change) -> Path:
    folder = tmp_path / name
    shutil.copytree(finished, folder)
    with np.load(folder / "encoder.npz") as npz:
        arrays = {key: npz[key] for key in npz.files}
    header = json.loads((folder / "encoder.json").read_text())
    change(arrays, header)
    np.savez(folder / "encoder.npz", **arrays)
    (folder / "encoder.json").write_text(json.dumps(header))
    return folder


def _grow(key: str):
    def change(arrays, header):
        arrays[key] = np.ones((4000, *arrays[key].shape[1:]))

    return change


@pytest.mark.parametrize(
    "key",
    ["gmm.precisions_cholesky_", "gmm.means_", "gmm.weights_", "bhattacharyya_"],
)
def test_an_encoder_array_of_the_wrong_shape_is_refused_before_any_kernel(
    finished, tmp_path, capsys, key
):
    folder = _tampered_encoder(finished, tmp_path, "tampered", _grow(key))
    refused(["analyse", str(folder)], capsys, "encoder.json", f"saved {key} has shape")


def test_an_encoder_file_whose_m_exceeds_its_components_is_refused(
    finished, tmp_path, capsys
):
    def huge_m(arrays, header):
        header["params"]["m"] = 10**9

    folder = _tampered_encoder(finished, tmp_path, "huge-m", huge_m)
    refused(["analyse", str(folder)], capsys, "m=1000000000 exceeds the saved")


@pytest.mark.parametrize("character", ["\x07", "\x00", "\x1b"])
def test_a_yaml_file_with_a_control_character_is_one_sentence(
    tmp_path, capsys, character
):
    config = tmp_path / "shared.yaml"
    config.write_text(f"base: planning-multimodal\nname: a{character}b\n")
    refused(["run", str(config)], capsys, "is not valid YAML", "unacceptable character")


def _small_run(tmp_path: Path, name: str, *archive: str) -> Path:
    out = tmp_path / name
    sets = [*SMALL, "encoder.m=2", "encoder.n_components=6", *archive]
    lfbd.run("planning-lower", overrides=sets, out=out, progress=False)
    return out


def _tampered_archive(folder: Path, change) -> None:
    with np.load(folder / "archive.npz", allow_pickle=False) as npz:
        arrays = {key: npz[key] for key in npz.files}
    header = json.loads(str(arrays["header"]))
    change(arrays, header)
    arrays["header"] = np.array(json.dumps(header))
    np.savez(folder / "archive.npz", **arrays)


def test_an_archive_header_cannot_raise_the_memory_limit(tmp_path, capsys):
    folder = _small_run(tmp_path, "grid", "archive.name=grid")

    def huge(arrays, header):
        header["archive_kwargs"] = {"resolution": 100_000, "max_cells": 10**15}

    _tampered_archive(folder, huge)
    refused(["analyse", str(folder)], capsys, "archive.npz", "of memory available")


def test_an_archive_header_gets_the_checks_of_a_config_section(tmp_path, capsys):
    folder = _small_run(tmp_path, "grid-types", "archive.name=grid")

    def wrong(arrays, header):
        header["archive_kwargs"] = {"resolution": "huge"}

    _tampered_archive(folder, wrong)
    refused(["analyse", str(folder)], capsys, "archive_kwargs.resolution = 'huge'")


def test_a_cvt_archive_file_must_hold_its_centroids(tmp_path, capsys):
    folder = _small_run(
        tmp_path,
        "cvt",
        "archive.name=cvt",
        "archive.centroids=40",
        "archive.samples=400",
    )

    def no_centroids(arrays, header):
        del arrays["centroids"]
        header["archive_kwargs"] = {"centroids": 40, "samples": 2_000_000}

    _tampered_archive(folder, no_centroids)
    refused(["analyse", str(folder)], capsys, "archive without its centroids")


def test_a_fifo_in_a_run_folder_never_hangs_a_reader(finished, tmp_path):
    import subprocess
    import sys

    folder = tmp_path / "fifo"
    shutil.copytree(finished, folder)
    (folder / "encoder.npz").unlink()
    os.mkfifo(folder / "encoder.npz")
    done = subprocess.run(
        [sys.executable, "-m", "lfbd.cli", "analyse", str(folder)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr[-2000:]
    assert "is not a regular file" in done.stderr and "Traceback" not in done.stderr


def test_a_sparse_giant_summary_is_refused_by_its_size(finished, tmp_path, capsys):
    folder = tmp_path / "giant"
    shutil.copytree(finished, folder)
    with open(folder / "summary.json", "r+b") as handle:
        handle.truncate(200 * 2**20)  # 200 MiB of holes: no disk, no memory
    refused(
        ["search", str(folder), "--likelihood", "most"],
        capsys,
        "summary.json",
        "MiB lfbd reads",
    )


def test_a_deflate_bomb_demo_file_is_refused_before_decompressing(
    tmp_path, capsys, monkeypatch
):
    import lfbd.utils._safe_read

    bomb = tmp_path / "demos.npz"
    np.savez_compressed(bomb, demo_0000=np.zeros((2**23, 2)))  # 128 MiB of zeros
    assert bomb.stat().st_size < 2**20
    # As on a machine with 200 MiB free: the members' sizes, read from the zip's
    # directory, are compared with it before anything is decompressed.
    monkeypatch.setattr(lfbd.utils._safe_read, "available_memory", lambda: 200 * 2**20)
    refused(
        ["run", "planning-multimodal", "--set", f"demos.path={bomb}"],
        capsys,
        "once uncompressed",
    )


@pytest.mark.parametrize("n_states", [30_000_000, 10**12])
def test_a_config_cannot_size_an_allocation_beyond_the_memory(
    finished, tmp_path, capsys, monkeypatch, n_states
):
    """A shared ``config.yaml`` with a huge ``environment.n_states`` made every reader
    (at 10^12) or the report (30 million: 447 GiB of rollouts) allocate without end."""
    monkeypatch.setattr("lfbd.utils._memory.available_memory", lambda: 2 * 2**30)
    run = tmp_path / "run"
    shutil.copytree(finished, run, ignore=shutil.ignore_patterns(".lfbd.lock"))
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["environment"]["n_states"] = n_states
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err
    assert f"n_states = {n_states}" in err and "GiB" in err
    assert len(err.strip().splitlines()) == 1
