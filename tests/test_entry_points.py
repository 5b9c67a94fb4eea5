"""The installed entry points are read once, and again after an install."""

from __future__ import annotations

import importlib.metadata as metadata

from lfbd.registry._entry_points import distribution_label, installed_entry_points

GROUP = "lfbd.test-probe"


def install(folder, name: str, target: str) -> None:
    """Writes a distribution's metadata as ``pip install`` would."""
    info = folder / f"{name.replace('-', '_')}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n"
    )
    (info / "entry_points.txt").write_text(f"[{GROUP}]\n{name} = {target}\n")


def test_an_install_on_sys_path_is_seen_by_the_next_lookup(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    assert installed_entry_points(GROUP) == ()
    install(tmp_path, "probe-one", "probe_one:Encoder")
    assert [ep.name for ep in installed_entry_points(GROUP)] == ["probe-one"]
    install(tmp_path, "probe-two", "probe_two:Encoder")
    found = installed_entry_points(GROUP)
    assert sorted(ep.name for ep in found) == ["probe-one", "probe-two"]
    assert sorted(distribution_label(ep) for ep in found) == [
        "probe-one 1.0",
        "probe-two 1.0",
    ]


def test_the_installation_is_read_once_while_it_stays_the_same(monkeypatch):
    calls = []
    real = metadata.entry_points

    def counting(**kwargs):
        calls.append(kwargs)
        return real(**kwargs)

    monkeypatch.setattr(metadata, "entry_points", counting)
    first = installed_entry_points("lfbd.encoders")
    assert installed_entry_points("lfbd.encoders") == first
    assert "gmm-topm" in {ep.name for ep in first}
    # Every group comes from that one scan of the installation.
    assert "planning" in {ep.name for ep in installed_entry_points("lfbd.environments")}
    assert calls == [{}]
