"""Checkpoints: a run killed at any moment and resumed gives the uninterrupted series sample by sample."""

import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from vane_dem import cli, scene, storage
from vane_dem import dem

pytestmark = pytest.mark.lammps

# a flowing packing (chaotic: any perturbation would grow), checkpoint every 4 samples
OVER = {"protocol.sigma0": 10.0, "protocol.t_w": 0.05, "numerics.checkpoint_interval": 0.002}
EXE = os.path.join(os.path.dirname(sys.executable), "vane-dem")


def _args(over):
    out = ["--quiet"]
    for k, v in over.items():
        out += ["--set", f"{k}={v!r}"]
    return out


def _reference(tmp_path, over):
    sc = scene.load_scene("tiny", over)
    ref = storage.read_record(dem.run(sc, tmp_path / "ref.h5"))
    assert ref.status == "complete"
    assert not dem.checkpoint_dir(tmp_path / "ref.h5").exists()  # removed on completion
    return sc, ref


def _kill_after(out, n_kill, over, timeout=60.0):
    """Start `vane-dem run` in a child, SIGKILL it once the record holds >= n_kill samples."""
    child = subprocess.Popen([EXE, "run", "tiny", "--out", str(out), *_args(over)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    n = 0
    try:
        deadline = time.time() + timeout
        while time.time() < deadline and child.poll() is None:
            time.sleep(0.05)
            try:
                n = len(storage.read_record(out))
            except (OSError, KeyError, ValueError):
                n = 0
            if n >= n_kill:
                break
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    return n


def _compare(ref, rec):
    assert rec.status == "complete"
    assert len(rec) == len(ref)
    worst = 0.0
    for k in ref.timeseries:
        if k == "wall_time":
            continue
        diff = np.max(np.abs(rec[k] - ref[k]))
        worst = max(worst, diff / max(np.max(np.abs(ref[k])), 1e-300))
        np.testing.assert_array_equal(rec[k], ref[k], err_msg=k)
    return worst


def _kill_resume_compare(tmp_path, over, n_kills, seed):
    sc, ref = _reference(tmp_path, over)
    assert ref["gamma"][-1] > 1e-2  # the vane moved: equality is not trivial
    rng = random.Random(seed)
    for i in range(n_kills):
        out = tmp_path / f"k{i}.h5"
        n_kill = rng.randrange(2, len(ref) - 10)
        n = _kill_after(out, n_kill, over)
        assert n >= n_kill, "the child never got there"
        # the record is readable after the kill and says it was not finished
        rec = storage.read_record(out)
        assert rec.status == "running" and len(rec) > 0
        state = dem.read_checkpoint(out)
        assert state is not None and state["n_samples"] <= len(rec)
        assert cli.main(["run", "tiny", "--out", str(out), "--resume", *_args(over)]) == 0
        res = storage.read_record(out)
        _compare(ref, res)
        assert res.meta["resumes"][-1]["from_sample"] == state["n_samples"]
        assert not dem.checkpoint_dir(out).exists()


def test_kill_and_resume_matches_uninterrupted(tmp_path):
    dem.prepare(scene.load_scene("tiny"))
    _kill_resume_compare(tmp_path, OVER, n_kills=3, seed=7)


@pytest.mark.slow
def test_kill_and_resume_many_times(tmp_path):
    dem.prepare(scene.load_scene("tiny"))
    over = {**OVER, "protocol.t_w": 0.2, "protocol.modulation_time": 0.05, "numerics.checkpoint_interval": 0.0015}
    _kill_resume_compare(tmp_path, over, n_kills=8, seed=11)


def test_resume_twice_in_a_row(tmp_path):
    """Kill, resume, kill the resumed run, resume again."""
    dem.prepare(scene.load_scene("tiny"))
    _, ref = _reference(tmp_path, OVER)
    out = tmp_path / "twice.h5"
    assert _kill_after(out, 20, OVER) >= 20
    child = subprocess.Popen([EXE, "run", "tiny", "--out", str(out), "--resume", *_args(OVER)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and child.poll() is None:
        time.sleep(0.05)
        try:
            if len(storage.read_record(out)) >= 60:
                break
        except (OSError, KeyError, ValueError):
            pass
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=10)
    assert cli.main(["run", "tiny", "--out", str(out), "--resume", *_args(OVER)]) == 0
    _compare(ref, storage.read_record(out))


def test_resume_complete_record_is_a_noop(tmp_path, capsys):
    over = {"grains.count": 0, "protocol.t_w": 0.002}
    out = tmp_path / "done.h5"
    assert cli.main(["run", "tiny", "--out", str(out), *_args(over)]) == 0
    before = out.stat().st_mtime_ns
    capsys.readouterr()
    assert cli.main(["run", "tiny", "--out", str(out), "--resume", *_args(over)]) == 0
    assert "already complete" in capsys.readouterr().err
    assert out.stat().st_mtime_ns == before


def test_resume_without_record_starts_fresh(tmp_path, capsys):
    over = {"grains.count": 0, "protocol.t_w": 0.002}
    out = tmp_path / "new.h5"
    assert cli.main(["run", "tiny", "--out", str(out), "--resume", *_args(over)]) == 0
    assert "starting from t = 0" in capsys.readouterr().err
    assert storage.read_record(out).status == "complete"


def test_resume_of_another_scene_is_refused(tmp_path, capsys, request):
    over = {"grains.count": 0, "protocol.t_w": 0.002}
    out = tmp_path / "a.h5"
    assert cli.main(["run", "tiny", "--out", str(out), *_args(over)]) == 0
    with storage.RecordWriter.reopen(out) as w:  # pretend it was interrupted
        w.set_status("running")

    request.getfixturevalue("no_lammps")  # from here on, LAMMPS must not start
    capsys.readouterr()
    rc = cli.main(["run", "tiny", "--out", str(out), "--resume", *_args({**over, "protocol.sigma0": 3.0})])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "protocol.sigma0" in err[0]


# --------------------------------------------------------------------------
# extension: a complete run with its final checkpoint kept, lengthened later

# modulated and flowing; the short run's 40 samples are 10 checkpoints of 4, so its end is one of the long run's
EXT = {"protocol.sigma0": 10.0, "protocol.t_w": 0.01, "atwood.area": 1.0e-7, "atwood.frequency": 200.0,
       "numerics.checkpoint_interval": 0.002}


def test_extended_run_is_the_uninterrupted_longer_run(tmp_path):
    """Short run kept, extended by --resume with a longer modulation: bit for bit the long run, twice over."""
    dem.prepare(scene.load_scene("tiny"))
    long_over = {**EXT, "protocol.modulation_time": 0.03}
    _, ref = _reference(tmp_path, long_over)
    assert ref["gamma"][-1] > 1e-2
    out = tmp_path / "ext.h5"
    assert cli.main(["run", "tiny", "--out", str(out), "--keep-checkpoint",
                     *_args({**EXT, "protocol.modulation_time": 0.01})]) == 0
    short = storage.read_record(out)
    assert len(short) == 40 and dem.read_checkpoint(out)["n_samples"] == 40  # the final checkpoint is kept
    for mt in (0.02, 0.03):  # two extensions in a row
        assert cli.main(["run", "tiny", "--out", str(out), "--resume", "--keep-checkpoint",
                         *_args({**EXT, "protocol.modulation_time": mt})]) == 0
    rec = storage.read_record(out)
    _compare(ref, rec)
    assert rec.meta["scene"]["protocol"]["modulation_time"] == 0.03
    assert rec.meta["run"]["n_samples"] == len(ref)
    assert [r["from_sample"] for r in rec.meta["resumes"]] == [40, 60]


def test_extending_a_hold_and_what_cannot_be_extended(tmp_path, capsys):
    """A hold lengthens by t_w; a record without its final checkpoint, or another change, is refused in one line."""
    over = {"grains.count": 0, "protocol.t_w": 0.002}
    kept, plain = tmp_path / "kept.h5", tmp_path / "plain.h5"
    assert cli.main(["run", "tiny", "--out", str(kept), "--keep-checkpoint", *_args(over)]) == 0
    assert cli.main(["run", "tiny", "--out", str(plain), *_args(over)]) == 0
    longer = {**over, "protocol.t_w": 0.004}
    ref = storage.read_record(dem.run(scene.load_scene("tiny", longer), tmp_path / "ref.h5"))
    assert cli.main(["run", "tiny", "--out", str(kept), "--resume", *_args(longer)]) == 0
    rec = storage.read_record(kept)
    assert len(rec) == len(ref) == 8
    np.testing.assert_allclose(rec["alpha"], ref["alpha"], rtol=1e-12, atol=1e-15)  # no grains: T/I, exactly
    assert not dem.checkpoint_dir(kept).exists()  # extended without --keep-checkpoint: now final
    capsys.readouterr()
    assert cli.main(["run", "tiny", "--out", str(plain), "--resume", *_args(longer)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "final checkpoint" in err[0] and "--keep-checkpoint" in err[0]
    shorter = {**over, "protocol.t_w": 0.001}
    assert cli.main(["run", "tiny", "--out", str(plain), "--resume", *_args(shorter)]) == 2
    assert "protocol.t_w" in capsys.readouterr().err


def test_extends_names_only_lengths():
    sc = scene.load_scene("tiny", {"protocol.modulation_time": 0.02})
    assert dem.extends(scene.load_scene("tiny", {"protocol.modulation_time": 0.04}), sc)
    assert not dem.extends(scene.load_scene("tiny", {"protocol.modulation_time": 0.01}), sc)
    assert not dem.extends(scene.load_scene("tiny", {"protocol.modulation_time": 0.04, "protocol.sigma0": 3.0}), sc)
    assert not dem.extends(scene.load_scene("tiny", {"protocol.modulation_time": 0.02, "protocol.t_w": 0.5}), sc)
    hold = scene.load_scene("tiny", {"protocol.t_w": 0.02})
    assert dem.extends(scene.load_scene("tiny", {"protocol.t_w": 0.03}), hold)
    assert not dem.extends(hold, hold)
