"""Refusals users meet first: resuming a record of another scene, scene files that are not UTF-8 text."""

import pytest

from vane_dem import cli, dem, scene, storage
from vane_dem.errors import InputError


def _one_line(capsys, argv):
    rc = cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1, err
    return err[0]


def _complete_record(path, sc):
    """A complete DEM record of ``sc`` as a run leaves it (two samples; no LAMMPS needed)."""
    with storage.RecordWriter(path, kind="dem_run", columns=dem.COLUMNS, meta={"scene": sc.to_dict()}) as w:
        w.append({k: [0.0, 1e-3] for k in dem.COLUMNS})
        w.set_status("complete")


def test_resume_of_a_complete_record_of_another_scene_is_refused(tmp_path, capsys, no_lammps):
    out = tmp_path / "done.h5"
    _complete_record(out, scene.load_scene("tiny"))
    before = out.stat().st_mtime_ns
    line = _one_line(capsys, ["run", "tiny", "--out", str(out), "--resume", "--set", "protocol.sigma0=3.0"])
    assert "protocol.sigma0" in line and "differs" in line
    assert out.stat().st_mtime_ns == before and not no_lammps


def test_resume_of_a_complete_record_of_the_same_scene_is_still_a_noop(tmp_path, capsys, no_lammps):
    out = tmp_path / "done.h5"
    _complete_record(out, scene.load_scene("tiny"))
    assert cli.main(["run", "tiny", "--out", str(out), "--resume"]) == 0
    assert "already complete" in capsys.readouterr().err
    assert dem.resume_plan(scene.load_scene("tiny"), out) == ("complete", None)


def test_resume_plan_checks_the_scene_of_a_complete_record(tmp_path):
    out = tmp_path / "done.h5"
    _complete_record(out, scene.load_scene("tiny"))
    with pytest.raises(InputError, match="protocol.sigma0"):
        dem.resume_plan(scene.load_scene("tiny", {"protocol.sigma0": 3.0}), out)


NOT_UTF8 = {
    "latin-1": "seed = 1\n# d\u00e9j\u00e0 vu\n".encode("latin-1"),
    "utf-16": "seed = 1\n".encode("utf-16"),
}


@pytest.mark.parametrize("encoding", sorted(NOT_UTF8))
@pytest.mark.parametrize("command", ["show", "study", "run", "prepare"])
def test_a_scene_file_that_is_not_utf8_is_one_line(command, encoding, tmp_path, capsys, no_lammps):
    bad = tmp_path / "BAD.toml"
    bad.write_bytes(NOT_UTF8[encoding])
    argv = {"show": ["scene", "show", str(bad)], "study": ["study", str(bad), "--out", str(tmp_path / "X")],
            "run": ["run", str(bad), "--out", str(tmp_path / "x.h5")], "prepare": ["prepare", str(bad)]}[command]
    line = _one_line(capsys, argv)
    assert "SCENE" in line and str(bad) in line and "UTF-8" in line
    assert not (tmp_path / "X").exists() and not no_lammps
