"""The vane in a real (tiny) packing: hold below threshold, flow above, reproducibility, records."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from vane_dem import cli, scene, storage
from vane_dem import dem

pytestmark = pytest.mark.lammps


def _record(tmp_path, name, **over):
    sc = scene.load_scene("tiny", {"protocol.t_w": 0.01, **over})
    return sc, storage.read_record(dem.run(sc, tmp_path / f"{name}.h5"))


def test_packing_is_prepared_once_and_sane():
    sc = scene.load_scene("tiny")
    p = dem.prepare(sc)
    st = p.stats
    assert st["n_created"] == st["n_requested"] == sc.n_grains
    assert 0.5 < st["phi"] < 0.7
    assert 3.0 < st["coordination"] < 7.0
    assert st["n_deleted"] > 0  # the vane took the place of some grains
    mtime = p.data_file.stat().st_mtime_ns
    p2 = dem.prepare(scene.load_scene("tiny", {"protocol.sigma0": 7.0}))
    assert p2.data_file == p.data_file and p2.data_file.stat().st_mtime_ns == mtime


def test_below_threshold_holds_above_flows(tmp_path):
    _, low = _record(tmp_path, "low", **{"protocol.sigma0": 2.0})
    _, high = _record(tmp_path, "high", **{"protocol.sigma0": 100.0})
    assert np.max(np.abs(low["gamma"])) < 2e-3
    assert abs(np.mean(low["gamma_dot"][len(low) // 2:])) < 0.5
    # the grains balance the applied torque when the vane holds
    assert np.mean(low["torque_contact"][len(low) // 2:]) == pytest.approx(-low["torque_applied"][-1], rel=0.1)
    assert high["gamma"][-1] > 0.1
    assert np.all(np.diff(high["gamma"][len(high) // 2:]) > 0)


def test_same_seed_same_series(tmp_path):
    _, a = _record(tmp_path, "a", **{"protocol.sigma0": 10.0})
    _, b = _record(tmp_path, "b", **{"protocol.sigma0": 10.0})
    for k in ("alpha", "omega", "torque_contact", "kinetic_energy"):
        np.testing.assert_array_equal(a[k], b[k])
    assert a["gamma"][-1] > 1e-3  # it moved, so equality is not trivial


def test_record_layout(tmp_path):
    sc, rec = _record(tmp_path, "r", **{"protocol.sigma0": 2.0, "protocol.modulation_time": 0.01,
                                        "atwood.waveform": "sine"})
    for k, u in {"time": "s", "torque_applied": "N m", "torque_contact": "N m", "alpha": "rad",
                 "omega": "rad/s", "sigma": "Pa", "gamma": "1", "gamma_dot": "1/s"}.items():
        assert rec.units[k] == u
    assert rec.meta["seed"] == sc.seed
    assert rec.meta["scene"]["grains"]["count"] == sc.n_grains
    assert rec.meta["provenance"]["lammps_version"] > 20250000
    assert "phi" in rec.meta["packing"]
    # the modulation is there and has the tank's amplitude
    mod = rec["time"] > 0.01 + 1e-9
    assert np.max(rec["sigma"][mod]) - sc.protocol.sigma0 == pytest.approx(sc.delta, rel=0.05)
    assert np.all(np.diff(rec["time"]) > 0)


def test_runaway_stops_with_message_and_keeps_samples(tmp_path, capsys):
    out = tmp_path / "run.h5"
    rc = cli.main(["run", "tiny", "--out", str(out), "--quiet", "--set", "protocol.sigma0=100",
                   "--set", "numerics.max_omega=20", "--set", "protocol.t_w=0.01"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "runaway" in err and "numerics.max_omega" in err
    rec = storage.read_record(out)
    assert rec.status.startswith("failed: vane runaway")
    assert rec.outcome is storage.Outcome.RUNAWAY and rec.outcome.flowed  # typed, as a study reads it
    assert len(rec) >= 1 and abs(rec["omega"][-1]) > 20


def test_killed_run_leaves_readable_record(tmp_path):
    dem.prepare(scene.load_scene("tiny"))  # packing in the cache, so the child starts running at once
    out = tmp_path / "killed.h5"
    code = ("from vane_dem import scene, dem; "
            "dem.run(scene.load_scene('tiny', {'protocol.t_w': 0.5}), %r)" % str(out))
    child = subprocess.Popen([sys.executable, "-c", code], env=os.environ.copy())
    try:
        deadline = time.time() + 60
        n = 0
        while time.time() < deadline:
            time.sleep(0.3)
            if out.exists():
                try:
                    n = len(storage.read_record(out))
                except (OSError, KeyError, ValueError):
                    # read while the child writes: a read that meets a flush half done is refused as damaged
                    # (DamagedFileError, a ValueError; the cut-short case is mended in storage._check_chunks,
                    # which measures the file again); the next poll sees it whole.  After the kill below,
                    # the record must read without error.
                    n = 0
                if n >= 5:
                    break
        assert n >= 5, "the child never recorded"
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    rec = storage.read_record(out)
    assert rec.status == "running"
    assert len(rec) >= n
    assert np.all(np.diff(rec["time"]) > 0) and np.all(np.isfinite(rec["alpha"]))


def test_stress_ramp_finds_threshold(tmp_path):
    from vane_dem.measure import threshold as dem_analysis

    sc, rec = _record(tmp_path, "ramp", **{"protocol.sigma0": 40.0, "protocol.ramp_rate": 2000.0,
                                           "protocol.t_w": 0.0, "protocol.stop_strain": 0.01})
    assert rec.status.startswith("complete (stopped")
    sy = dem_analysis.threshold_stress(rec)
    # held at 2 Pa (test above), flows well before the 40 Pa ceiling
    assert 2.0 < sy < 40.0
    assert rec["time"][-1] < sc.duration


# A 2-rank run against the serial one (tiny, sigma0 = 10, step load: the packing flows, then arrests near
# gamma = 0.1).  MPI sums forces in another order, so the two part at round-off (1e-16) and the chaotic
# dynamics amplifies that; the tolerances are the measured round-off sensitivity of this very run
# (2026-12-14, this LAMMPS build): 10 serial runs, each with one grain moved by one ulp in x, changed
# alpha and omega by at most 5e-12 (relative) over the first 4 samples (2 ms), growing about x100 per ms
# after, and a 2-rank run without checkpoints stayed as close (<= 6e-13).  Early samples: within 1e-8
# (that bound with a 2e3 margin for other builds and compilers).  The final strain (30 ms), set by the
# chaotic transient, scattered with sigma = 4.1 % of its value over those 11 runs (max deviation 7.4 %):
# within 4 sqrt(2) sigma = 23 % (two independent draws, 4 sigma).  With checkpoints the early samples obey
# the same bound (the second test below).
EARLY_SAMPLES, EARLY_REL, FINAL_REL = 4, 1e-8, 0.23


def _serial_and_two_ranks(tmp_path, **over):
    mpiexec = os.path.join(os.path.dirname(sys.executable), "mpiexec")
    dem.prepare(scene.load_scene("tiny"))
    over = {"protocol.sigma0": 10.0, **over}
    args = [a for k, v in over.items() for a in ("--set", f"{k}={v!r}")]
    exe = os.path.join(os.path.dirname(sys.executable), "vane-dem")
    subprocess.run([mpiexec, "-n", "2", exe, "run", "tiny", "--out", str(tmp_path / "m2.h5"), "--quiet", *args],
                   check=True)
    _, serial = _record(tmp_path, "m1", **over)
    par = storage.read_record(tmp_path / "m2.h5")
    assert par.status == "complete" and par.meta["provenance"]["mpi_ranks"] == 2
    assert len(par) == len(serial)
    return serial, par


def _assert_early_samples_agree(serial, par):
    for k in ("alpha", "omega"):
        a, b = serial[k][:EARLY_SAMPLES], par[k][:EARLY_SAMPLES]
        np.testing.assert_allclose(b, a, rtol=EARLY_REL, atol=0, err_msg=k)


@pytest.mark.slow
def test_two_mpi_ranks_same_physics(tmp_path):
    serial, par = _serial_and_two_ranks(tmp_path, **{"protocol.t_w": 0.03, "numerics.checkpoint_interval": float("inf")})
    _assert_early_samples_agree(serial, par)
    assert serial["gamma"][-1] > 0.05  # it flowed: the comparison means something
    assert par["gamma"][-1] == pytest.approx(serial["gamma"][-1], rel=FINAL_REL)


@pytest.mark.slow
def test_two_mpi_ranks_with_checkpoints_same_physics(tmp_path):
    """A 2-rank run with a checkpoint after every sample stays with the serial one (round-off only).

    Until the checkpoint set the system up and wrote its restart ``noinit``
    (:func:`vane_dem.dem.checkpoint.write_checkpoint`), ``write_restart``'s own init
    under MPI misfiled the contact history: 2e-3 relative in alpha at sample 2, the
    round-off bound being 5e-12; with the fix, alpha and omega within 1.1e-13 over the
    first 4 samples (measured 2026-12-19).
    """
    serial, par = _serial_and_two_ranks(tmp_path, **{"protocol.t_w": 0.003, "numerics.checkpoint_interval": 0.0005})
    _assert_early_samples_agree(serial, par)


def test_lammps_drive_equals_numpy_drive(tmp_path):
    """The torque LAMMPS applied (ramp, hold, triangle) is the documented law at every sample."""
    from vane_dem.dem import drive

    sc, rec = _record(tmp_path, "drv", **{"protocol.sigma0": 2.0, "protocol.ramp_rate": 400.0,
                                          "protocol.t_w": 0.002, "protocol.modulation_time": 0.01})
    np.testing.assert_allclose(rec["torque_applied"], drive.applied_torque(sc, rec["time"]),
                               rtol=1e-9, atol=1e-12 * sc.torque0)
    assert rec["sigma"][0] < 0.5 * sc.protocol.sigma0  # the ramp is there
