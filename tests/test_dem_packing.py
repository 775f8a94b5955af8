"""Packing preparation: what counts as settled, a packing that starts at rest, seeds that all prepare."""

import math

import numpy as np
import pytest

from vane_dem import dem, scene, storage
from vane_dem.dem import packing
from vane_dem.dem.profile import Lammps
from vane_dem.scene import mean_grain_volume

pytestmark = pytest.mark.lammps


def _data_section(path, name):
    """The rows of one section of a LAMMPS data file, as floats."""
    lines = path.read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip() == name) + 2
    rows = []
    for ln in lines[start:]:
        if not ln.strip():
            break
        rows.append([float(x) for x in ln.split()])
    return np.array(rows)


def test_a_lone_grain_spinning_on_the_floor_keeps_its_spin_and_still_counts_as_settled():
    """No contact resists a spin about its own normal (no twisting friction).

    One grain dropped into the tiny cell's empty box rests on the floor with
    one contact; given a spin about z it keeps it (its rotational energy
    stays, to 1e-9), which the old settling test (translational + rotational
    energy) would never call rest.  The translational test does, and stops it.
    """
    sc = scene.load_scene("tiny", {"grains.count": 0, "numerics.settle_max_time": 0.2})
    g = sc.grains
    z0 = 2 * g.diameter
    with Lammps(sc) as lmp:
        packing._pour(lmp, sc, packing._Column.of(sc))  # the box, contact model and walls, no grains
        lmp.command(f"create_atoms 1 single 0.0 0.0 {z0} units box")
        lmp.command(f"set atom 1 diameter {g.diameter}")
        lmp.command(f"set atom 1 density {g.density}")
        lmp.command("group grains type 1")  # groups are static: add the new grain
        t_fall = math.sqrt(2 * z0 / sc.gravity.g)
        packing.settle(lmp, sc, 1, t_fall, "landing", False)  # lands, comes to rest, is stopped
        lmp.command("set atom 1 omega 0.0 0.0 300.0")
        lmp.run(2000)
        spin0 = lmp.thermo()["c_rg"]
        t, ke, spin = packing.settle(lmp, sc, 1, 0.05, "spinning", False)
        omega = np.ctypeslib.as_array(lmp.lmp.gather_atoms("omega", 1, 3)).copy()
        z = lmp.gather()[0][0, 2]
    tol = sc.numerics.settle_ke * g.density * mean_grain_volume(g.diameter, g.polydispersity) \
        * sc.gravity.g * g.diameter
    assert z < g.diameter  # on the floor, nothing else to touch
    assert spin0 > 1e3 * tol  # far above what the old test would have accepted
    assert spin == pytest.approx(spin0, rel=1e-9)  # 0.05 s later the spin is undamped
    assert ke < tol and t == pytest.approx(0.05, abs=1e-3)  # settled at the first check after t_min
    np.testing.assert_array_equal(omega, 0.0)  # and stopped


def test_a_prepared_packing_starts_at_rest():
    pk = dem.prepare(scene.load_scene("tiny"))
    v = _data_section(pk.data_file, "Velocities")
    assert len(v) == pk.stats["n_grains"] + pk.stats["vane_spheres"]
    np.testing.assert_array_equal(v[:, 1:], 0.0)  # velocities and angular velocities
    assert pk.stats["rest_spin_ke"] >= 0.0
    assert set(pk.stats["wall_s"]) == {"pour", "settle", "vane", "total"}
    assert pk.stats["wall_s"]["total"] >= pk.stats["wall_s"]["settle"] > 0.0


# a sample of the 50 consecutive seeds per bundled packing that analysis/bench_prepare/ prepared
# (tiny, demo and letter share one packing recipe; default has its own)
SEED_SAMPLE = [("tiny", 4242 + k) for k in (7, 23, 49)] + [("default", 20240601 + k) for k in (3, 31)]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "seed"), SEED_SAMPLE)
def test_consecutive_seeds_prepare(name, seed):
    sc = scene.load_scene(name, {"seed": seed})
    pk = dem.prepare(sc, force=True)
    assert pk.stats["n_created"] == sc.n_grains_inserted
    assert 0.55 < pk.stats["phi"] < 0.68
    assert 3.5 < pk.stats["coordination"] < 5.0
    assert pk.stats["resettle_time"] < sc.numerics.settle_max_time


def test_run_contact_changes_the_runs_law_not_the_packing():
    base = scene.load_scene("tiny")
    other = scene.load_scene("tiny", {"run_contact.tangential": "linear_history", "run_contact.friction": 100.0,
                                      "run_contact.restitution": 0.9})
    assert scene.packing_key(other) == scene.packing_key(base)  # one packing for both
    prep, run = (dem.contact_variables(other, 1e-2, run=r)["paircoeff"] for r in (False, True))
    assert prep == dem.contact_variables(base, 1e-2, run=True)["paircoeff"]  # the preparation keeps [grains]
    assert "tangential mindlin_rescale/force NULL 1.0 0.5 " in prep and f"{base.grains.youngs_modulus!r} 0.5 0.3 " in prep
    assert "tangential linear_history " in run and " 1.0 100.0 damping" in run
    assert f"{base.grains.youngs_modulus!r} 0.9 0.3 " in run  # hertz/material E e nu: the run's restitution
    # a record written before [run_contact] existed is of the scene with its defaults
    old = base.to_dict()
    old.pop("run_contact")
    assert scene.differences(base, old) == [] and scene.differences(other, old) == [
        "run_contact.friction", "run_contact.restitution", "run_contact.tangential"]


@pytest.mark.parametrize("model", ["mindlin/force", "mindlin_rescale", "mindlin_rescale/force", "linear_history"])
def test_every_tangential_model_runs_on_the_shared_packing(tmp_path, model):
    over = {"protocol.sigma0": 10.0, "protocol.t_w": 0.005}
    # the runs of the base under mindlin, on the scene's own mindlin_rescale/force packing
    base = scene.load_scene("tiny", {**over, "run_contact.tangential": "mindlin"})
    other = scene.load_scene("tiny", {**over, "run_contact.tangential": model})
    a = storage.read_record(dem.run(base, tmp_path / "a.h5"))
    b = storage.read_record(dem.run(other, tmp_path / "b.h5"))
    assert b.meta["packing"]["key"] == a.meta["packing"]["key"]
    assert b.meta["scene"]["run_contact"]["tangential"] == model
    assert a.status.startswith("complete") and b.status.startswith("complete")
    # the same grains at the same positions, another law: the response differs from the first contacts on
    assert not np.array_equal(a["torque_contact"], b["torque_contact"])


def test_a_runs_restitution_changes_its_damping_on_the_shared_packing(tmp_path):
    over = {"protocol.sigma0": 10.0, "protocol.t_w": 0.005}
    base = scene.load_scene("tiny", over)
    other = scene.load_scene("tiny", {**over, "run_contact.restitution": 0.9})
    a = storage.read_record(dem.run(base, tmp_path / "a.h5"))
    b = storage.read_record(dem.run(other, tmp_path / "b.h5"))
    assert b.meta["packing"]["key"] == a.meta["packing"]["key"] and b.meta["scene"]["run_contact"]["restitution"] == 0.9
    assert a.status.startswith("complete") and b.status.startswith("complete")
    # weaker damping, the same grains: the vane's load transient rings differently
    assert not np.array_equal(a["torque_contact"], b["torque_contact"])


def test_a_runs_time_step_is_its_own_on_the_shared_packing(tmp_path):
    over = {"protocol.sigma0": 10.0, "protocol.t_w": 0.005}
    base = scene.load_scene("tiny", over)
    fine = scene.load_scene("tiny", {**over, "numerics.run_dt_fraction": 0.5 * base.numerics.dt_fraction})
    assert scene.packing_key(fine) == scene.packing_key(base)  # one packing, prepared at the scene's step
    assert dem.contact_variables(fine, 1e-2)["dt"] == dem.contact_variables(base, 1e-2)["dt"]
    assert dem.contact_variables(fine, 1e-2, run=True)["dt"] == pytest.approx(0.5 * scene.timestep(base))
    a = storage.read_record(dem.run(base, tmp_path / "a.h5"))
    b = storage.read_record(dem.run(fine, tmp_path / "b.h5"))
    assert b.meta["packing"]["key"] == a.meta["packing"]["key"]
    assert b.meta["run"]["dt"] == pytest.approx(0.5 * a.meta["run"]["dt"], rel=1e-12)
    assert b.status.startswith("complete") and len(b) == len(a)
    np.testing.assert_allclose(b["time"], a["time"], rtol=0, atol=a.meta["run"]["dt"])  # the same samples
    # the same packing under the same load: the response agrees to the step's error, not bit for bit
    assert not np.array_equal(a["torque_contact"], b["torque_contact"])


def test_a_runs_skin_is_its_own_on_the_shared_packing(tmp_path):
    over = {"protocol.sigma0": 10.0, "protocol.t_w": 0.005}
    base = scene.load_scene("tiny", over)
    d = base.grains.diameter
    thin = scene.load_scene("tiny", {**over, "numerics.run_skin": "0.02 d"})
    assert scene.packing_key(thin) == scene.packing_key(base)  # one packing, prepared at the scene's skin
    assert dem.contact_variables(thin, 1e-2)["skin"] == dem.contact_variables(base, 1e-2)["skin"] == 0.2 * d
    assert dem.contact_variables(thin, 1e-2, run=True)["skin"] == pytest.approx(0.02 * d, rel=1e-12)
    a = storage.read_record(dem.run(base, tmp_path / "a.h5"))
    b = storage.read_record(dem.run(thin, tmp_path / "b.h5"))
    assert b.meta["scene"]["numerics"]["run_skin"] == pytest.approx(0.02 * d, rel=1e-12)
    assert b.status.startswith("complete") and len(b) == len(a)
    assert not np.array_equal(a["torque_contact"], b["torque_contact"])  # the other lists' order: round-off
    # no contact missed or added: the load's response agrees to round-off, far inside the transient's own size
    for col in ("gamma", "omega"):
        assert np.max(np.abs(b[col] - a[col])) <= 1e-6 * np.ptp(a[col]), col


def test_records_of_another_packing_are_neither_resumed_nor_reused(tmp_path, monkeypatch):
    from vane_dem.errors import InputError
    from vane_dem.scene import derived
    from vane_dem.study.running import execute

    sc = scene.load_scene("tiny", {"protocol.sigma0": 2.0, "protocol.t_w": 0.005})
    out = dem.run(sc, tmp_path / "r.h5")
    assert dem.resume_plan(sc, out)[0] == "complete" and execute.reusable(out, sc)
    monkeypatch.setattr(derived, "packing_key", lambda s: "0" * 16)  # as if the preparation had changed since
    with pytest.raises(InputError, match="the preparation changed since"):
        dem.resume_plan(sc, out)
    assert not execute.reusable(out, sc)
