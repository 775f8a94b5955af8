"""``vane-dem export``: a DEM record as a rheometer-style table (known answers on a synthetic record)."""

import csv

import numpy as np
import pytest

from vane_dem import cli, dem, scene, storage

HEADER = ["point", "segment", "time [s]", "torque_applied [N m]", "torque_contact [N m]", "angle [rad]",
          "angular_velocity [rad/s]", "shear_stress [Pa]", "shear_strain [%]", "shear_rate [1/s]", "viscosity [Pa s]"]


def _record(path, sc, n=40):
    t = np.linspace(0.0, sc.duration, n)
    rate = np.where(np.arange(n) % 5 == 0, 0.0, 0.5 + t)  # every fifth sample at rest
    cols = {name: np.zeros(n) for name in dem.COLUMNS}
    cols.update(time=t, torque_applied=1e-9 * (1 + t), alpha=2.0 * t, omega=rate / sc.strain_per_angle,
                sigma=1e-9 * (1 + t) * sc.stress_per_torque, gamma=2.0 * t * sc.strain_per_angle, gamma_dot=rate)
    meta = {"scene": sc.to_dict(), "derived": scene.derive(sc).as_dict(), "seed": sc.seed, "scene_name": sc.name,
            "provenance": {"vane_dem": "test", "lammps_version": 20250722}}
    with storage.RecordWriter(path, kind="dem_run", columns=dem.COLUMNS, meta=meta) as w:
        w.append(cols)
        w.set_status("complete")
    return cols


def test_export_table_known_answers(tmp_path, capsys):
    sc = scene.load_scene("tiny", {"protocol.ramp_rate": 400.0, "protocol.t_w": 0.01, "atwood.amplitude": 1e-4,
                                   "atwood.frequency": 200.0, "protocol.modulation_time": 0.02})
    cols = _record(tmp_path / "run.h5", sc)
    assert cli.main(["export", str(tmp_path / "run.h5"), "--out", str(tmp_path / "run.csv")]) == 0
    lines = (tmp_path / "run.csv").read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("# ")]
    keys = {ln[2:].split(":")[0] for ln in head}
    assert {"scene", "seed", "R [m]", "R0 [m]", "H0 [m]", "stress_per_torque [Pa/(N m)]", "strain_per_angle [1/rad]",
            "vane_dem", "lammps"} <= keys
    assert f"# seed: {sc.seed}" in head and "# scene: tiny" in head
    # the instantaneous viscosity is said to be one, apart from the study's eta_DEM
    visc = next(ln for ln in head if ln.startswith("# viscosity:"))
    assert "instantaneous" in visc and "eta_DEM" in visc and "," not in visc
    rows = list(csv.reader(lines[len(head):]))
    assert rows[0] == HEADER and len(rows) == 41
    body = rows[1:]
    assert [int(r[0]) for r in body] == list(range(1, 41))
    t = np.array([float(r[2]) for r in body])
    t_ramp, t_mod = sc.ramp_time, sc.ramp_time + sc.protocol.t_w
    expect = np.where(t < t_ramp, "ramp", np.where(t < t_mod, "hold", "modulation"))
    assert [r[1] for r in body] == expect.tolist() and {"ramp", "hold", "modulation"} == set(expect.tolist())
    strain = np.array([float(r[8]) for r in body])
    assert strain == pytest.approx(100 * cols["gamma"], rel=1e-9)
    for r, s, g in zip(body, cols["sigma"], cols["gamma_dot"]):
        assert (r[10] == "") == (g == 0.0)
        if g:
            assert float(r[10]) == pytest.approx(s / g, rel=1e-9)


def test_export_refuses_what_is_not_a_dem_run(tmp_path, capsys):
    with storage.RecordWriter(tmp_path / "sim.h5", kind="fluidity_simulation", columns={"time": "s"}) as w:
        w.set_status("complete")
    assert cli.main(["export", str(tmp_path / "sim.h5"), "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "fluidity_simulation" in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "x.csv").exists()
    (tmp_path / "junk.h5").write_bytes(b"not hdf5")
    assert cli.main(["export", str(tmp_path / "junk.h5"), "--out", str(tmp_path / "x.csv")]) == 2


def test_export_never_destroys_a_file(tmp_path, capsys):
    sc = scene.load_scene("tiny", {"protocol.t_w": 0.01})
    _record(tmp_path / "run.h5", sc)
    _record(tmp_path / "other.h5", sc)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    for out, why in ((tmp_path / "run.h5", "is the record itself"), (tmp_path / "." / "run.h5", "is the record itself"),
                     (tmp_path / "other.h5", "exists; pass --overwrite")):
        assert cli.main(["export", str(tmp_path / "run.h5"), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert why in err and "--out" in err and len(err.splitlines()) == 1
    assert cli.main(["export", str(tmp_path / "run.h5"), "--out", str(tmp_path / "run.h5"), "--overwrite"]) == 2
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing touched
    assert cli.main(["export", str(tmp_path / "run.h5"), "--out", str(tmp_path / "t.csv")]) == 0
    assert cli.main(["export", str(tmp_path / "run.h5"), "--out", str(tmp_path / "t.csv")]) == 2  # now it exists
    assert cli.main(["export", str(tmp_path / "run.h5"), "--out", str(tmp_path / "t.csv"), "--overwrite"]) == 0
