"""Provenance: every record traces back to its command, scene text, code commit, host and versions."""

import re

from vane_dem import cli, provenance, scene, storage


def test_simulate_record_carries_its_provenance(tmp_path, capsys):
    out = tmp_path / "sim.h5"
    argv = ["theory", "simulate", "--G", "1e4", "--a", "1", "--r", "100", "--sigma0", "700", "--delta", "50",
            "--freq", "1", "--periods", "5", "--samples", "20", "--out", str(out)]
    assert cli.main(argv) == 0
    rec = storage.read_record(out)
    p = rec.meta["provenance"]
    assert p["command_line"] == ["vane-dem", *argv] and p["overrides"] == {}
    assert {"lammps", "mpich", "numpy", "scipy", "h5py", "MDAnalysis", "matplotlib", "dask"} <= set(p["packages"])
    assert p["packages"]["numpy"] and p["host"] and p["started"] <= rec.finished
    assert p["git_commit"] is None or re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", p["git_commit"])


def test_scene_origin_and_text_travel_with_the_scene(tmp_path):
    sc = scene.load_scene("tiny", {"protocol.sigma0": 3.0})
    assert sc.origin == "tiny" and "[grains]" in sc.source
    again = scene.with_overrides(sc, {"protocol.t_w": 0.02})
    assert again.origin == "tiny" and again.source == sc.source
    f = tmp_path / "my.toml"
    f.write_text(sc.source)
    mine = scene.load_scene(f)
    assert mine.origin == str(f.resolve()) and not scene.differences(mine, scene.load_scene("tiny"))
    raw, _ = scene.read_raw("tiny")
    a, b = (scene.build_scene(dict(raw), name="x", origin=o, source=o) for o in ("here", "there"))
    assert a == b and hash(a) == hash(b)  # where a scene came from is not part of its identity
    p = provenance.collect(scene=mine)
    assert p["scene"] == {"name": "my", "origin": str(f.resolve()), "text": sc.source}


def test_cli_notes_the_set_overrides(capsys):
    assert cli.main(["scene", "show", "tiny", "--set", "protocol.sigma0=3.5", "--json"]) == 0
    inv = provenance.invocation()
    assert inv["overrides"] == {"protocol.sigma0": 3.5} and inv["command_line"][:3] == ["vane-dem", "scene", "show"]


def test_version_names_lammps(capsys):
    import pytest

    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    out = capsys.readouterr().out
    assert exc.value.code == 0 and out.startswith("vane_dem ") and f"LAMMPS {provenance.versions()['lammps']}" in out
