"""The bare vane in an empty cell (grains.count = 0) under a constant torque."""

import numpy as np
import pytest

from vane_dem import scene, storage
from vane_dem import dem

pytestmark = pytest.mark.lammps


def _run(tmp_path, name, **over):
    sc = scene.load_scene("tiny", {"grains.count": 0, "protocol.ramp_rate": float("inf"),
                                   "protocol.t_w": 0.01, **over})
    rec = storage.read_record(dem.run(sc, tmp_path / f"{name}.h5"))
    assert rec.status == "complete"
    return sc, rec


def test_constant_torque_parabola(tmp_path):
    sc, rec = _run(tmp_path, "k")
    inertia = scene.inertia_eff(sc)
    T = sc.torque0
    t = rec["time"]
    expected = T * t**2 / (2 * inertia)
    assert rec["alpha"][-1] > 0.2  # the test means something: the vane turned
    np.testing.assert_allclose(rec["alpha"], expected, rtol=1e-2)
    np.testing.assert_allclose(rec["omega"], T * t / inertia, rtol=1e-2)
    np.testing.assert_allclose(rec["sigma"], sc.protocol.sigma0, rtol=1e-12)
    np.testing.assert_allclose(rec["gamma"], rec["alpha"] * sc.strain_per_angle, rtol=1e-12)
    assert np.max(np.abs(rec["torque_contact"])) < 1e-6 * T  # no grains, no contact torque


def test_the_runs_own_time_step_integrates_the_same_parabola(tmp_path):
    sc, rec = _run(tmp_path, "fine", **{"numerics.run_dt_fraction": 0.1})
    assert rec.meta["run"]["dt"] == pytest.approx(0.1 * scene.rayleigh_time(sc), rel=1e-12)
    assert scene.timestep(sc) == pytest.approx(sc.numerics.dt_fraction * scene.rayleigh_time(sc))  # the packing's
    assert rec.meta["run"]["steps_per_sample"] == round(sc.sampling.interval / rec.meta["run"]["dt"])
    t = rec["time"]
    np.testing.assert_allclose(np.diff(t), sc.sampling.interval, rtol=0.05)  # the same sampling
    inertia, T = scene.inertia_eff(sc), sc.torque0
    assert rec["alpha"][-1] > 0.2
    np.testing.assert_allclose(rec["alpha"], T * t**2 / (2 * inertia), rtol=1e-2)


def test_hanging_mass_inertia_lowers_acceleration(tmp_path):
    # a larger pulley at the same sigma0: m r_p^2 = T0 r_p / g + ... grows, acceleration drops
    sc1, r1 = _run(tmp_path, "a", **{"atwood.pulley_radius": 1e-3})
    sc3, r3 = _run(tmp_path, "b", **{"atwood.pulley_radius": 3e-3})
    acc1 = 2 * r1["alpha"][-1] / r1["time"][-1] ** 2
    acc3 = 2 * r3["alpha"][-1] / r3["time"][-1] ** 2
    I1, I3 = scene.inertia_eff(sc1), scene.inertia_eff(sc3)
    I_vane = scene.vane_mass_inertia(sc1)[3]
    assert acc1 / acc3 == pytest.approx(I3 / I1, rel=1e-2)
    assert acc1 / acc3 > 2.0
    # without m r_p^2 the vane would accelerate several times faster
    assert acc1 < 0.5 * sc1.torque0 / I_vane


def test_drive_through_every_phase_turns_the_vane_by_the_torque_integral(tmp_path):
    # ramp (8 samples), hold, then one triangle period: the drive's formula changes text at each phase
    sc, rec = _run(tmp_path, "phases", **{"protocol.ramp_rate": 2.0 / 0.004, "protocol.t_w": 0.003,
                                          "protocol.modulation_time": 0.01})
    assert sc.ramp_time > 0 and sc.delta_torque > 0.05 * sc.torque0
    dt, inertia = scene.timestep(sc), scene.inertia_eff(sc)
    steps = rec["step"].astype(int)
    t = dt * np.arange(steps[-1] + 1)
    T = dem.drive.applied_torque(sc, t)
    # fix rigid's half kicks integrate the torque by the trapezoid rule on the step grid
    L = np.concatenate([[0.0], np.cumsum(0.5 * dt * (T[1:] + T[:-1]))])
    np.testing.assert_allclose(rec["omega"], L[steps] / inertia, rtol=1e-9, atol=1e-12 * np.max(np.abs(L)) / inertia)
    np.testing.assert_allclose(rec["torque_applied"], T[steps], rtol=1e-14)
    # the contact torque is the body's torque less the applied one averaged over the same steps: here nothing
    assert np.max(np.abs(rec["torque_contact"])) < 1e-12 * sc.torque0
