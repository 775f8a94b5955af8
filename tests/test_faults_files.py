"""Damaged records: refused within seconds, in one line that names the file; never waited on.

HDF5's SWMR reader retries a read whose checksum fails with a back-off that
doubles from 1 ns, 100 times by default: a record whose tail was lost made
``read_record``, ``export``, ``run --resume`` and a study rerun sleep
forever.  Every case here is timed.
"""

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from vane_dem import cli, storage
from vane_dem.storage import records
from vane_dem.errors import DamagedFileError

FAST_S = 5.0  # a refusal takes well under a second; 5 s leaves room for a loaded machine


def _record(path, n=3000, *, killed=False):
    """A record of ``n`` samples: closed (complete), or left by a writer killed with os._exit."""
    code = f"""
import os, numpy as np
from vane_dem import storage
w = storage.RecordWriter({str(path)!r}, kind="dem_run", columns={{"time": "s", "gamma": "1"}}, overwrite=True,
                         chunk=64)
for i in range({n} // 7):
    w.append({{"time": np.arange(7.0) + 7 * i, "gamma": np.ones(7)}})
if {killed!r}:
    os._exit(0)
w.set_status("complete")
w.close()
"""
    subprocess.run([sys.executable, "-c", code], check=True)
    return path


def _cut(src, dst, fraction):
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])
    return dst


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    d = tmp_path_factory.mktemp("records")
    return {"complete": _record(d / "complete.h5"), "killed": _record(d / "killed.h5", killed=True)}


DAMAGE = [("complete", 0.5), ("complete", 0.75), ("complete", 0.99), ("killed", 0.3), ("killed", 0.6)]


@pytest.mark.parametrize("kind,fraction", DAMAGE)
def test_a_record_cut_short_is_refused_at_once(sources, tmp_path, kind, fraction):
    bad = _cut(sources[kind], tmp_path / f"cut {kind} {fraction}.h5", fraction)
    t0 = time.perf_counter()
    with pytest.raises(DamagedFileError) as err:
        storage.read_record(bad)
    assert time.perf_counter() - t0 < FAST_S
    assert str(bad) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("content", [b"", b"not an HDF5 file at all\n" * 10, b"\x89HDF\r\n\x1a\n"])
def test_empty_foreign_and_stub_files_are_refused(tmp_path, content):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(content)
    with pytest.raises(DamagedFileError, match="bad.h5"):
        storage.read_record(bad)


def test_whole_and_killed_records_still_read(sources):
    assert storage.read_record(sources["complete"]).status == "complete"
    rec = storage.read_record(sources["killed"])  # a killed writer's file keeps every flushed sample
    assert rec.status == "running" and len(rec) == 3000 // 7 * 7
    np.testing.assert_array_equal(rec["time"], np.arange(len(rec), dtype=float))


def test_a_killed_record_cut_short_is_never_read_as_zeros(sources, tmp_path):
    # its chunk index can survive the cut: HDF5 would read the lost chunks as zeros, silently
    for fraction in (0.9, 0.99):
        with pytest.raises(DamagedFileError, match="reaches byte"):
            storage.read_record(_cut(sources["killed"], tmp_path / f"k{fraction}.h5", fraction))


def test_a_file_grown_since_the_read_began_is_not_cut_short(sources):
    # a live writer extends the file between the reader's first look at its length and its chunk index
    with records._swmr_reader(sources["complete"]) as f:
        d = f["timeseries"]["time"]
        size = sources["complete"].stat().st_size
        records._check_chunks(d, sources["complete"], size // 2)  # the length measured again: whole
        records._check_chunks(d, sources["complete"], size)


def _one_line_exit(capsys, argv, code):
    t0 = time.perf_counter()
    assert cli.main(argv) == code
    assert time.perf_counter() - t0 < FAST_S + 10.0  # scene loading included
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    return err


def test_export_refuses_a_damaged_record(sources, tmp_path, capsys):
    bad = _cut(sources["complete"], tmp_path / "half.h5", 0.5)
    err = _one_line_exit(capsys, ["export", str(bad), "--out", str(tmp_path / "x.csv")], 2)
    assert "half.h5" in err and "cut short" in err
    assert not (tmp_path / "x.csv").exists()


def test_resume_refuses_a_damaged_record_before_lammps(sources, tmp_path, capsys, no_lammps):
    bad = _cut(sources["killed"], tmp_path / "run.h5", 0.3)
    err = _one_line_exit(capsys, ["run", "tiny", "--out", str(bad), "--resume", "--quiet"], 2)
    assert "run.h5" in err and "cannot be resumed" in err


def test_reopening_a_damaged_record_is_refused(sources, tmp_path):
    bad = _cut(sources["complete"], tmp_path / "r.h5", 0.5)
    with pytest.raises(DamagedFileError):
        storage.RecordWriter.reopen(bad)
    assert not list(tmp_path.glob(".r.h5*"))  # neither a reserve nor a temporary copy is left behind


def test_a_study_rerun_replaces_a_damaged_record(tmp_path):
    from vane_dem import study
    from synthetic_runner import DEMO_PLAIN, SyntheticRunner

    over = {**DEMO_PLAIN, "study.sigma0": [4.0], "study.points": [[0.5, 100.0]], "study.replicas": 1,
            "study.delta_fraction": False}
    sc, spec = study.load_study("demo", over)
    out = tmp_path / "study"
    study.run_study(sc, spec, out, runner=SyntheticRunner(), workers=1, progress=False, figure_formats=())
    runs = out / "replicas" / "r00" / "runs"
    victim = sorted(runs.glob("*.h5"))[-1]
    whole = storage.read_record(victim)
    _cut(victim, victim, 0.5)
    t0 = time.perf_counter()
    study.run_study(sc, spec, out, runner=SyntheticRunner(), workers=1, progress=False, figure_formats=())
    assert time.perf_counter() - t0 < 120.0
    again = storage.read_record(victim)  # run again, and the same run: the synthetic records are deterministic
    assert again.status == whole.status and again.status.startswith("complete")
    np.testing.assert_array_equal(again["gamma"], whole["gamma"])
    assert os.path.getsize(victim) > 0


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o002, 0o664)])
def test_a_record_reopened_after_a_kill_keeps_the_users_umask(tmp_path, mask, mode):
    import stat

    path = _record(tmp_path / "k.h5", n=70, killed=True)  # reopening copies it to a fresh file (the SWMR flag)
    old = os.umask(mask)
    try:
        storage.RecordWriter.reopen(path).close()
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert len(storage.read_record(path)) == 70
