"""The one place that writes files: whole-or-nothing products and kill-proof records."""

import json
import os
import signal
import stat
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from vane_dem import storage


def test_failed_write_leaves_the_previous_file_whole(tmp_path):
    p = tmp_path / "summary.json"
    storage.write_json(p, {"a": 1})
    with pytest.raises(RuntimeError):
        with storage.atomic_path(p) as tmp:
            tmp.write_text('{"a": 2, "trunc')
            raise RuntimeError("killed half-way")
    assert json.loads(p.read_text()) == {"a": 1}
    assert [q.name for q in tmp_path.iterdir()] == ["summary.json"]  # no temporary left behind


def test_json_never_holds_nan(tmp_path):
    with pytest.raises(ValueError):
        storage.write_json(tmp_path / "x.json", {"eta": float("nan")})
    assert not (tmp_path / "x.json").exists()


def test_record_survives_sigkill_mid_run(tmp_path):
    path = tmp_path / "run.h5"
    script = textwrap.dedent(f"""
        import os, signal, numpy as np
        from vane_dem import storage
        w = storage.RecordWriter({str(path)!r}, kind="test", columns={{"time": "s", "x": "m"}}, meta={{"seed": 1}})
        for i in range(200):
            w.append({{"time": np.arange(10) + 10 * i, "x": np.ones(10)}})
            if i == 137:
                os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True)
    assert proc.returncode == -signal.SIGKILL
    rec = storage.read_record(path)
    assert rec.status == "running" and len(rec) == 1380
    assert np.array_equal(rec["time"], np.arange(1380)) and rec.units == {"time": "s", "x": "m"}
    assert rec.meta["seed"] == 1
    # and it can be reopened to continue
    w = storage.RecordWriter.reopen(path)
    w.append({"time": [1380.0], "x": [2.0]})
    w.set_status("complete")
    w.close()
    assert len(storage.read_record(path)) == 1381


def test_a_ctrl_c_leaves_failed_interrupted(tmp_path):
    path = tmp_path / "rec.h5"
    with pytest.raises(KeyboardInterrupt):
        with storage.RecordWriter(path, kind="dem_run", columns={"time": "s"}) as w:
            w.append({"time": [0.0, 1.0]})
            raise KeyboardInterrupt
    rec = storage.read_record(path)
    assert rec.status == "failed: interrupted" and len(rec) == 2
    assert storage.failure_status(RuntimeError("")) == "failed: RuntimeError"
    assert storage.failure_status(ValueError("x" * 900)).startswith("failed: xxx")
    assert len(storage.failure_status(ValueError("x" * 900))) == 500


def test_records_carry_their_start_and_end_times(tmp_path):
    path = tmp_path / "rec.h5"
    w = storage.RecordWriter(path, kind="dem_run", columns={"time": "s"})
    w.append({"time": [0.0]})
    running = storage.read_record(path)
    assert running.status == "running" and running.finished == "" and running.created
    w.set_status("complete")
    w.close()
    rec = storage.read_record(path)
    assert rec.layout_version == storage.LAYOUT_VERSION == "1.2"
    assert rec.finished >= rec.created and rec.finished[:4] == rec.created[:4]
    w = storage.RecordWriter.reopen(path)  # a resume: running again until its new end
    assert storage.read_record(path).finished == ""
    w.set_status("complete")
    w.close()
    assert storage.read_record(path).finished


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_files_keep_the_users_umask(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        paths = [storage.write_json(tmp_path / "s.json", {"a": 1}), storage.write_text(tmp_path / "r.md", "x"),
                 storage.write_csv(tmp_path / "p.csv", {"a": np.arange(3.0)}, {"a": "Pa"}),
                 storage.write_tree(tmp_path / "study.h5", {"x": (np.arange(3.0), "s")})]
    finally:
        os.umask(old)
    assert {p.name: stat.S_IMODE(p.stat().st_mode) for p in paths} == {p.name: mode for p in paths}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)  # no temporary left
