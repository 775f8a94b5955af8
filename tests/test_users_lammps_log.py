"""``--lammps-log PATH`` keeps LAMMPS's log of a run or a preparation, and changes nothing in the run."""

import numpy as np
import pytest

from vane_dem import cli, dem, scene, storage

pytestmark = pytest.mark.lammps

SHORT = ["--set", "protocol.t_w=0.005", "--quiet"]


def test_run_log_holds_lammps_output_and_the_run_is_unchanged(tmp_path, capsys):
    dem.prepare(scene.load_scene("tiny"))  # cached: both runs below start from the same packing
    log = tmp_path / "logs" / "run.log"  # its folder does not exist yet
    assert cli.main(["run", "tiny", "--out", str(tmp_path / "with.h5"), "--lammps-log", str(log), *SHORT]) == 0
    assert cli.main(["run", "tiny", "--out", str(tmp_path / "without.h5"), *SHORT]) == 0
    text = log.read_text()
    assert "Loop time" in text and "read_data" in text and "fix" in text
    a, b = (storage.read_record(tmp_path / f"{n}.h5") for n in ("with", "without"))
    assert a.status == b.status == "complete" and len(a) == len(b) > 0
    for k in a.timeseries:
        if k != "wall_time":
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # a second run to the same log replaces it: the log is that run's alone
    assert cli.main(["run", "tiny", "--out", str(tmp_path / "again.h5"), "--lammps-log", str(log), *SHORT]) == 0
    assert log.read_text().count("read_data") == text.count("read_data")


def test_prepare_log(tmp_path, capsys):
    sc = scene.load_scene("tiny", {"grains.count": 0, "seed": 91})  # no grains: a preparation in a second
    log = tmp_path / "prepare.log"
    assert cli.main(["prepare", "tiny", "--set", "grains.count=0", "--set", "seed=91", "--quiet",
                     "--lammps-log", str(log)]) == 0
    assert "write_data" in log.read_text() and "create_box" in log.read_text()
    assert dem.cached_packing(sc) is not None
    capsys.readouterr()
    # cached now: LAMMPS does not run, and the command says so rather than leave an empty promise
    again = tmp_path / "again.log"
    assert cli.main(["prepare", "tiny", "--set", "grains.count=0", "--set", "seed=91", "--quiet",
                     "--lammps-log", str(again)]) == 0
    assert not again.exists() and "cached" in capsys.readouterr().err


def test_unwritable_log_path_is_refused_before_lammps(tmp_path, capsys, no_lammps):
    for cmd in (["run", "tiny", "--out", str(tmp_path / "x.h5")], ["prepare", "tiny", "--force"]):
        rc = cli.main([*cmd, "--lammps-log", str(tmp_path), "--quiet"])  # a folder, not a file
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "--lammps-log" in err[0] and str(tmp_path) in err[0], err
