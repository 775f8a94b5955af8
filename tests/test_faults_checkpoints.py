"""Damaged checkpoints: checked before LAMMPS reads them, two kept, a damaged latest falls back to the previous.

LAMMPS ``read_restart`` spins on a restart file with flipped bytes; nothing
checked it first.  Now every checkpoint carries the size and SHA-256 of its
two files, and a resume that passes over a damaged one says so in one line
and still gives the uninterrupted series bit for bit.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from vane_dem import cli, dem, scene, storage
from vane_dem.dem.checkpoint import file_digest

pytestmark = pytest.mark.lammps

# a flowing packing (chaotic: a perturbation would show), a checkpoint every 4 samples
OVER = {"protocol.sigma0": 10.0, "protocol.t_w": 0.03, "numerics.checkpoint_interval": 0.002}
ARGS = ["--quiet"] + [a for k, v in OVER.items() for a in ("--set", f"{k}={v!r}")]
EXE = os.path.join(os.path.dirname(sys.executable), "vane-dem")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.h5"
    dem.run(scene.load_scene("tiny", OVER), out)
    return storage.read_record(out)


def _killed(out, n_kill, timeout=90.0):
    """A record of ``vane-dem run`` SIGKILLed once it holds >= n_kill samples (its checkpoints left)."""
    child = subprocess.Popen([EXE, "run", "tiny", "--out", str(out), *ARGS], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    deadline = time.time() + timeout
    try:
        while time.time() < deadline and child.poll() is None:
            time.sleep(0.05)
            try:
                if len(storage.read_record(out)) >= n_kill:
                    break
            except (OSError, ValueError, KeyError):
                pass
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    state = json.loads((dem.checkpoint_dir(out) / "state.json").read_text())
    assert "previous" in state, "the test needs two checkpoints"
    return state


def _flip(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _same_series(rec, ref):
    assert rec.status == "complete" and len(rec) == len(ref)
    for k in ref.timeseries:
        if k != "wall_time":
            np.testing.assert_array_equal(rec[k], ref[k], err_msg=k)


def _resume(out, capsys):
    assert cli.main(["run", "tiny", "--out", str(out), "--resume", *ARGS]) == 0
    return capsys.readouterr().err


def test_checkpoints_carry_checksums_and_the_previous_one(tmp_path):
    out = tmp_path / "k.h5"
    state = _killed(out, 20)
    ck = dem.checkpoint_dir(out)
    for st in (state, state["previous"]):
        assert st["n_samples"] % 4 == 0
        for k in ("restart", "rigid"):
            assert (ck / st[k]).stat().st_size == st["bytes"][k]
            assert file_digest(ck / st[k]) == st["sha256"][k]
    assert state["previous"]["n_samples"] == state["n_samples"] - 4
    # Older ones are removed.  The kill may land inside one checkpoint's write, leaving one more file: the
    # next checkpoint's restart before state.json names it, or the one before ``previous`` not yet deleted.
    # Without the clean-up the first 20 samples would leave all five.
    kept = {state["restart"], state["previous"]["restart"]}
    stale = [int(p.name[5:14]) for p in ck.glob("*.restart") if p.name not in kept]
    assert len(stale) <= 1
    assert set(stale) <= {state["previous"]["n_samples"] - 4, state["n_samples"] + 4}


@pytest.mark.parametrize("damage", ["flip restart", "truncate rigid", "delete restart"])
def test_a_damaged_latest_checkpoint_falls_back_to_the_previous(tmp_path, reference, capsys, damage):
    out = tmp_path / "k.h5"
    state = _killed(out, 20)
    ck = dem.checkpoint_dir(out)
    what, part = damage.split()
    f = ck / state[part]
    if what == "flip":
        _flip(f)
    elif what == "truncate":
        os.truncate(f, f.stat().st_size // 2)
    else:
        f.unlink()
    t0 = time.perf_counter()
    err = _resume(out, capsys)
    assert time.perf_counter() - t0 < 120.0
    assert err.count(f"checkpoint at sample {state['n_samples']}") == 1  # said once, though planned twice
    assert f"resuming from the one before it (sample {state['previous']['n_samples']})" in err
    _same_series(storage.read_record(out), reference)
    assert storage.read_record(out).meta["resumes"][0]["from_sample"] == state["previous"]["n_samples"]


def test_with_both_checkpoints_damaged_the_run_starts_again(tmp_path, reference, capsys):
    out = tmp_path / "k.h5"
    state = _killed(out, 20)
    ck = dem.checkpoint_dir(out)
    _flip(ck / state["restart"])
    _flip(ck / state["previous"]["restart"])
    err = _resume(out, capsys)
    assert "no whole checkpoint is left" in err and "starting from t = 0" in err
    rec = storage.read_record(out)
    _same_series(rec, reference)
    assert not rec.meta.get("resumes")


def test_an_unreadable_state_file_is_said_and_the_run_starts_again(tmp_path, reference, capsys):
    out = tmp_path / "k.h5"
    _killed(out, 20)
    (dem.checkpoint_dir(out) / "state.json").write_text('{"n_samples": 2')
    err = _resume(out, capsys)
    assert "state.json is unreadable" in err
    _same_series(storage.read_record(out), reference)
