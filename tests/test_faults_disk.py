"""A full disk ends a run in one line, ``failed: no space left on device``, every flushed sample readable.

A record on a full disk gave 10 tracebacks and a bus error and was left
``running``; a packing written by LAMMPS ``write_data`` on a full disk was
published cut short.  The tests fill a small RAM file system of their own
(``mount -t tmpfs``), so they need the right to mount: without it they are
skipped, with the reason.
"""

import contextlib
import os
import shutil
import subprocess

import numpy as np
import pytest

from vane_dem import cli, dem, scene, storage
from vane_dem.errors import DiskFullError, RunError


@contextlib.contextmanager
def small_disk(path, kib):
    path.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={kib}k", "tmpfs", str(path)], capture_output=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a small file system here ({res.stderr.decode().strip() or res.returncode})")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def _fill(disk, leave_kib):
    """Fill ``disk`` but for ``leave_kib`` KiB."""
    free = shutil.disk_usage(disk).free
    with open(disk / "filler", "wb") as fh:
        fh.write(b"\0" * max(0, free - leave_kib * 1024))


def test_a_record_on_a_full_disk_fails_cleanly_with_every_flushed_sample(tmp_path):
    with small_disk(tmp_path / "d", 2048) as disk:
        _fill(disk, storage.RecordWriter.RESERVE_BYTES // 1024 + 200)
        path = disk / "r.h5"
        written = 0
        with pytest.raises(DiskFullError, match="no space left on device"):
            with storage.RecordWriter(path, kind="dem_run", columns={"time": "s", "gamma": "1"}, chunk=256) as w:
                while True:  # until the disk is full
                    w.append({"time": np.arange(64.0) + written, "gamma": np.ones(64)})
                    written += 64
        rec = storage.read_record(path)
        assert rec.status == "failed: no space left on device"
        assert len(rec) >= written > 0  # every sample appended before the failure is there
        np.testing.assert_array_equal(rec["time"][:written], np.arange(float(written)))
        assert not (disk / ".r.h5.reserve").exists()


@pytest.mark.lammps
def test_a_run_on_a_full_disk_says_so_in_one_line(tmp_path, capsys):
    dem.prepare(scene.load_scene("tiny"))  # the packing is in the session's cache, not on the small disk
    with small_disk(tmp_path / "d", 4096) as disk:
        _fill(disk, storage.RecordWriter.RESERVE_BYTES // 1024 + 60)
        out = disk / "r.h5"
        assert cli.main(["run", "tiny", "--out", str(out), "--quiet", "--set", "protocol.t_w=0.05"]) == 1
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "no space left on device" in err, err
        rec = storage.read_record(out)
        assert rec.status == "failed: no space left on device"
        os.remove(disk / "filler")  # room again: the run resumes (here from t = 0: no checkpoint was written)
        assert cli.main(["run", "tiny", "--out", str(out), "--quiet", "--set", "protocol.t_w=0.05", "--resume"]) == 0
        assert storage.read_record(out).status == "complete"


@pytest.mark.lammps
def test_a_packing_on_a_full_disk_is_not_published(tmp_path, monkeypatch):
    with small_disk(tmp_path / "d", 256) as disk:
        _fill(disk, 40)  # the tiny packing's data file is ~60 KiB
        monkeypatch.setenv("VANE_DEM_CACHE", str(disk))
        with pytest.raises(RunError, match="incomplete packing file|no space left"):
            dem.prepare(scene.load_scene("tiny"), force=True)
        assert not list(disk.glob("*.data")) and not list(disk.glob("*.json"))
