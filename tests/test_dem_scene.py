"""Scene loading, lengths in grain diameters, derived factors, ``scene show --json``."""

import json
import math

import pytest

from vane_dem import cli, scene
from vane_dem.dem import drive
from vane_dem.errors import InputError


def test_lengths_in_diameters_and_overrides():
    sc = scene.load_scene("tiny", {"cell.R": "5 d", "protocol.sigma0": 3.0})
    assert sc.cell.R == pytest.approx(5 * sc.grains.diameter)
    assert sc.protocol.sigma0 == 3.0
    sc2 = scene.load_scene("tiny", {"cell.R": 1.1e-3})
    assert sc2.cell.R == 1.1e-3


def test_stress_and_strain_factors():
    sc = scene.load_scene("default")
    R0, H0, R = sc.vane.R0, sc.vane.H0, sc.cell.R
    assert sc.stress_per_torque == pytest.approx(1 / (2 * math.pi * R0**2 * H0), rel=1e-12)
    assert sc.strain_per_angle == pytest.approx(R0 / (R - R0), rel=1e-12)
    # the mass is derived so that the torque at mean immersion gives sigma0
    T = sc.atwood.pulley_radius * (sc.mass * sc.gravity.g - sc.buoyancy_mean)
    assert T * sc.stress_per_torque == pytest.approx(sc.protocol.sigma0, rel=1e-12)
    # delta from the tank: r_p rho_w g A z_amp / (2 pi R0^2 H0)
    a = sc.atwood
    assert sc.delta == pytest.approx(a.pulley_radius * a.water_density * sc.gravity.g * a.area * a.amplitude
                                     * sc.stress_per_torque, rel=1e-12)


def test_drive_formula_matches_numpy():
    sc = scene.load_scene("default", {"atwood.waveform": "triangle"})
    import numpy as np

    t = np.linspace(0, sc.duration, 7)
    T = drive.applied_torque(sc, t)
    assert T[0] == 0.0
    tm = drive.modulation_start(sc)
    assert drive.applied_torque(sc, np.array([tm + 0.25 / sc.atwood.frequency]))[0] == pytest.approx(
        sc.torque0 + sc.delta_torque, rel=1e-9)
    z = drive.immersion(sc, np.array([tm + 0.25 / sc.atwood.frequency]))[0]
    assert z == pytest.approx(sc.atwood.immersion - sc.atwood.amplitude)


def test_show_json_keys(capsys):
    rc = cli.main(["scene", "show", "default", "--json", "--set", "grains.count=0"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("rayleigh_time", "dt", "stiffness_number", "inertial_time", "inertia_eff",
              "stress_per_torque", "strain_per_angle", "n_grains"):
        assert k in d and k in d["derived"]
    assert d["n_grains"] == 0 and d["grains"]["count"] == 0
    sc = scene.load_scene("default", {"grains.count": 0})
    assert d["dt"] == pytest.approx(sc.numerics.dt_fraction * d["rayleigh_time"])
    assert d["inertia_eff"] == pytest.approx(scene.vane_mass_inertia(sc)[3] + sc.mass * sc.atwood.pulley_radius**2)


def test_stiffness_number_and_inertial_time():
    sc = scene.load_scene("default")
    d = scene.derive(sc).as_dict()
    P = sc.grains.density * sc.grains.phi_nominal * sc.gravity.g * sc.vane.depth
    assert d["stiffness_number"] == pytest.approx((sc.grains.youngs_modulus / P) ** (2 / 3))
    assert d["inertial_time"] == pytest.approx(sc.grains.diameter * math.sqrt(sc.grains.density / P))


def test_packing_key_ignores_protocol_but_not_seed():
    a = scene.load_scene("tiny")
    assert scene.packing_key(a) == scene.packing_key(scene.load_scene("tiny", {"protocol.sigma0": 9.0}))
    assert scene.packing_key(a) != scene.packing_key(scene.load_scene("tiny", {"seed": 7}))


def test_packing_key_stable_under_with_overrides():
    a = scene.load_scene("default")
    b = scene.with_overrides(a, {"protocol.t_w": 1.0})
    assert b.n_grains == a.n_grains and b.protocol.t_w == 1.0
    assert scene.packing_key(a) == scene.packing_key(b)


@pytest.mark.parametrize("name", ["tiny", "demo", "letter", "default"])
def test_a_scene_is_rebuilt_from_its_stored_data(name):
    sc = scene.load_scene(name)
    data = json.loads(json.dumps(sc.to_dict()))  # what a record's metadata holds ("inf" as a string)
    back = scene.from_dict(data)
    # the count (what LAMMPS pours, part of the packing's key) is kept; the fill height is derived from it again
    assert scene.packing_key(back) == scene.packing_key(sc) and back.grains.count == sc.grains.count
    assert set(scene.differences(back, sc)) <= {"grains.fill_height"}
    vol = scene.mean_grain_volume(sc.grains.diameter, sc.grains.polydispersity)
    half_grain = 0.5 * vol / (sc.grains.phi_nominal * math.pi * sc.cell.R**2)
    assert abs(back.grains.fill_height - sc.grains.fill_height) <= half_grain
    assert data == json.loads(json.dumps(sc.to_dict()))  # the caller's data is left as it was
    # overrides apply as they do to the scene itself
    assert scene.differences(scene.from_dict(data, {"grains.youngs_modulus": 2e7}),
                             scene.with_overrides(sc, {"grains.youngs_modulus": 2e7})) == []


def test_stored_data_of_an_older_layout_takes_the_defaults():
    data = scene.load_scene("tiny").to_dict()
    data.pop("run_contact")
    del data["grains"]["tangential"]
    back = scene.from_dict(data)
    # a record without grains.tangential was written when mindlin was the default: read as what it ran under
    assert back.run_contact.restitution is None and back.grains.tangential == "mindlin" == scene.LEGACY_TANGENTIAL
    # a scene file that names no law gets today's default, mindlin_rescale/force (what the bundled scenes name)
    raw, _ = scene.read_raw("tiny")
    del raw["grains"]["tangential"]
    assert scene.build_scene(raw).grains.tangential == "mindlin_rescale/force" == scene.load_scene("tiny").grains.tangential
    with pytest.raises(Exception, match="run_contact.restitution"):
        scene.from_dict(data, {"run_contact.restitution": 0.0})


def test_the_runs_time_step_is_their_own_only_where_set():
    base = scene.load_scene("tiny")
    fine = scene.load_scene("tiny", {"numerics.run_dt_fraction": 0.1})
    assert scene.dt_fraction(base, run=True) == scene.dt_fraction(base) == base.numerics.dt_fraction
    assert scene.dt_fraction(fine, run=True) == 0.1 and scene.dt_fraction(fine) == base.numerics.dt_fraction
    assert scene.timestep(fine, run=True) == pytest.approx(0.1 * scene.rayleigh_time(fine), rel=1e-15)
    assert scene.derive(fine).dt == scene.timestep(fine, run=True)  # what `scene show` prints: the runs' step


def test_gran_hertz_history_takes_only_its_own_tangential_model():
    hertz = {"grains.pair_style": "gran/hertz/history"}
    with pytest.raises(InputError, match="gran/hertz/history") as exc:
        scene.load_scene("tiny", {**hertz, "grains.tangential": "mindlin_rescale"})
    assert (exc.value.field, exc.value.value) == ("grains.tangential", "mindlin_rescale")
    with pytest.raises(InputError, match="gran/hertz/history") as exc:
        scene.load_scene("tiny", {**hertz, "grains.tangential": "mindlin", "run_contact.tangential": "linear_history"})
    assert (exc.value.field, exc.value.value) == ("run_contact.tangential", "linear_history")
    assert "\n" not in str(exc.value)
    # the bundled scenes name mindlin_rescale/force: gran/hertz/history alone is refused, naming the law to give
    with pytest.raises(InputError, match="allowed mindlin") as exc:
        scene.load_scene("tiny", hertz)
    assert (exc.value.field, exc.value.value) == ("grains.tangential", "mindlin_rescale/force")
    # what it honours: mindlin, the runs' tangential unset or mindlin, and the runs' friction and restitution
    # (they enter its coefficients)
    hertz = {**hertz, "grains.tangential": "mindlin"}
    sc = scene.load_scene("tiny", hertz)
    assert sc.grains.tangential == "mindlin" and sc.run_contact.tangential is None
    scene.load_scene("tiny", {**hertz, "run_contact.tangential": "mindlin", "run_contact.friction": 1000.0,
                              "run_contact.restitution": 0.9})
    # a record's stored scene is checked the same way
    with pytest.raises(InputError, match="run_contact.tangential"):
        scene.from_dict(sc.to_dict(), {"run_contact.tangential": "mindlin_rescale/force"})
    # under pair_style granular every tangential model stays allowed
    for model in scene.TANGENTIAL:
        scene.load_scene("tiny", {"grains.tangential": model, "run_contact.tangential": model})
