"""Issue 5: the pieces of the speed-against-error sweep (analysis/accuracy.py, new scene options).

The sweep itself (analysis/dem_accuracy.py) is long and stays out of the test run;
one test runs the comparison-table builder on two short real runs of the demo scene.
"""

import math

import pytest

from vane_dem import scene
from vane_dem import dem
from vane_dem.dem import drive
from vane_dem.errors import InputError

import accuracy as acc

#: gran/hertz/history takes one tangential law, mindlin (the bundled scenes name mindlin_rescale/force)
HERTZ = {"grains.pair_style": "gran/hertz/history", "grains.tangential": "mindlin"}


@pytest.fixture(scope="module")
def demo():
    return scene.load_scene("demo")


# --- scales, against hand-computed values --------------------------------


def test_rayleigh_time_by_hand(demo):
    # smallest grain r = 0.5 * 200 um * 0.85 = 85 um; G = 1e7 / 2.6 Pa
    r, G = 85e-6, 1e7 / 2.6
    hand = math.pi * r * math.sqrt(2500 / G) / (0.1631 * 0.3 + 0.8766)
    assert hand == pytest.approx(7.3559e-6, rel=1e-4)
    assert scene.rayleigh_time(demo) == pytest.approx(hand, rel=1e-12)
    assert scene.timestep(demo) == pytest.approx(0.25 * hand, rel=1e-12)


def test_inertial_time_and_stiffness_number_by_hand(demo):
    # P = rho phi g h = 2500 * 0.6 * 9.81 * (3 * 200 um) = 8.829 Pa
    P = 2500 * 0.6 * 9.81 * 6e-4
    assert scene.lithostatic_pressure(demo) == pytest.approx(8.829, rel=1e-12)
    assert acc.inertial_time(demo) == pytest.approx(2e-4 * math.sqrt(2500 / P), rel=1e-12)
    assert acc.inertial_time(demo) == pytest.approx(3.3655e-3, rel=1e-4)
    assert acc.stiffness_number(demo) == pytest.approx((1e7 / P) ** (2 / 3), rel=1e-12)
    assert acc.stiffness_number(demo) == pytest.approx(scene.derive(demo).stiffness_number, rel=1e-12)
    # 100 Hz is 2.97 inertial times
    assert acc.frequency_for_period(demo, 1 / (100 * acc.inertial_time(demo))) == pytest.approx(100.0)


def test_stiffness_scan_gives_intended_E(demo):
    Es = acc.stiffness_scan(demo, [1e3, 1e4, 1e5])
    assert Es == pytest.approx([8.829 * 1e3**1.5, 8.829e6, 8.829 * 1e5**1.5], rel=1e-12)
    assert Es[0] == pytest.approx(2.792e5, rel=1e-3) and Es[2] == pytest.approx(2.792e8, rel=1e-3)
    for k, E in zip([1e3, 1e4, 1e5], Es):
        assert acc.stiffness_number(scene.with_overrides(demo, {"grains.youngs_modulus": E})) == pytest.approx(k)
    with pytest.raises(ValueError):
        acc.youngs_for_stiffness(demo, 0.0)


def test_tank_amplitude_for_delta(demo):
    z = drive.tank_amplitude(demo, 1.0)
    assert scene.with_overrides(demo, {"atwood.amplitude": z}).delta == pytest.approx(1.0, rel=1e-12)


# --- new scene options ------------------------------------------------------


def test_hertz_history_coefficients(demo):
    c = scene.hertz_history_coeffs(demo)
    E, nu = 1e7, 0.3
    assert c["kn"] == pytest.approx(4 / 3 * E / (2 * (1 - nu**2)))
    assert c["kt"] == pytest.approx(4 * E / (2 * (1 + nu)) / (2 - nu))
    assert c["gamma_t"] == pytest.approx(c["gamma_n"] / 2)
    # the linearised contact of two mean grains at the vane-depth load has restitution e = 0.5
    e_star, r_star = E / (2 * (1 - nu**2)), 0.5e-4
    m_star = 0.5 * 2500 * math.pi * (2e-4) ** 3 / 6
    d0 = (3 * 8.829 * 4e-8 / (4 * e_star * math.sqrt(r_star))) ** (2 / 3)
    k = 2 * e_star * math.sqrt(r_star * d0)
    for e, gamma_n in ((0.5, c["gamma_n"]), (0.9, scene.hertz_history_coeffs(demo, restitution=0.9)["gamma_n"])):
        beta = m_star * gamma_n * math.sqrt(r_star * d0) / (2 * math.sqrt(m_star * k))
        assert math.exp(-math.pi * beta / math.sqrt(1 - beta**2)) == pytest.approx(e, rel=1e-9)


def test_vane_spacing_option(demo):
    assert len(scene.vane_spheres(demo)) == 68  # the default vane is unchanged
    smooth = scene.with_overrides(demo, {"vane.spacing": 0.5})
    pts = scene.vane_spheres(smooth)
    assert len(pts) == 7 + 4 * 7 * 7
    # outer edge still at R0 - t/2, spacing at most 0.5 t
    t = demo.vane.thickness
    xs = sorted({round(x, 12) for x, y, z in pts if abs(y) < 1e-12 and x > 0})
    assert xs[-1] == pytest.approx(demo.vane.R0 - t / 2)
    assert max(b - a for a, b in zip([0.0, *xs], xs)) <= 0.5 * t + 1e-12
    # same vane mass, inertia within a few per cent of I_eff
    assert scene.vane_mass_inertia(smooth)[0] == pytest.approx(scene.vane_mass_inertia(demo)[0], rel=1e-12)
    assert scene.inertia_eff(smooth) == pytest.approx(scene.inertia_eff(demo), rel=0.05)
    assert scene.packing_key(smooth) != scene.packing_key(demo)


@pytest.mark.parametrize("over, field", [
    ({"vane.spacing": 0.1}, "vane.spacing"),
    ({"vane.spacing": 1.5}, "vane.spacing"),
    ({"grains.pair_style": "gran/hooke"}, "grains.pair_style"),
    ({"numerics.omp_threads": 2}, "numerics.omp_threads"),  # granular has no /omp
    ({"numerics.omp_threads": -1, **HERTZ}, "numerics.omp_threads"),
])
def test_new_options_validated(demo, over, field):
    with pytest.raises(InputError) as exc:
        scene.with_overrides(demo, over)
    assert field in str(exc.value)


def test_omp_accepted_with_hertz_history(demo):
    sc = scene.with_overrides(demo, {**HERTZ, "numerics.omp_threads": 2})
    assert sc.numerics.omp_threads == 2
    # threads do not shape the packing
    assert scene.packing_key(sc) == scene.packing_key(scene.with_overrides(demo, HERTZ))


def test_contact_vars_strings(demo):
    v = dem.contact_variables(demo, 1e-2)
    assert v["pairstyle"] == "granular" and v["omp"] == 0
    assert v["paircoeff"].startswith("* * hertz/material 10000000.0 0.5 0.3 tangential mindlin_rescale/force NULL 1.0 0.5")
    assert v["wallmodel"] == "granular " + v["paircoeff"][4:]
    hh = dem.contact_variables(scene.with_overrides(demo, HERTZ), 1e-2)
    assert hh["pairstyle"].startswith("gran/hertz/history ") and hh["paircoeff"] == "* *"
    assert hh["wallmodel"].startswith("hertz/history ") and hh["wallmodel"].endswith(" 0.5 1")


# --- comparison table and defaults -----------------------------------------


def _row(factor, label, wall, s, c, e, ref=False):
    return {"factor": factor, "label": label, "value": 0, "reference": ref, "wall": wall, "wall_per_sim_s": wall,
            "sigma_Y": s, "c1": c, "eta_fd": e}


def test_comparison_table_and_defaults_synthetic():
    res = [_row("dt", "fine", 10, 10.0, 1.0, 100.0, ref=True), _row("dt", "mid", 5, 10.3, 1.02, 97.0),
           _row("dt", "coarse", 2, 11.0, 1.0, 100.0),
           _row("E", "stiff", 20, 10.0, 1.0, 100.0, ref=True), _row("E", "soft", 4, 10.0, 1.15, 100.0),
           _row("seed", "a", 1, 10.0, 1.0, 100.0, ref=True), {**_row("seed", "b", 1, 10.0, 1.2, 104.0)}]
    noise = acc.noise_levels(res)
    assert noise["n_replicas"] == 2 and noise["sigma_Y"] == 0.0
    assert noise["c1"] == pytest.approx(math.sqrt(0.02) / 1.1)
    rows = acc.comparison_table(res, noise=noise)
    by = {(r["factor"], r["label"]): r for r in rows}
    assert by[("dt", "mid")]["dev_sigma_Y"] == pytest.approx(0.03) and by[("dt", "mid")]["ok_all"] == "ok"
    assert by[("dt", "coarse")]["ok_sigma_Y"] == "noise" or by[("dt", "coarse")]["ok_sigma_Y"] == "off"
    assert by[("dt", "mid")]["speedup"] == pytest.approx(2.0)
    # c1 off by 15 %, within 2 sqrt(2) x 12.9 % noise: not resolvable
    assert by[("E", "soft")]["ok_c1"] == "noise" and by[("E", "soft")]["ok_all"] == "noise"
    d = acc.choose_defaults(rows)
    assert d["dt"]["label"] in ("mid", "coarse")
    assert d["E"] == {"label": "soft", "value": 0, "resolved": False, "verdict": "noise",
                      "speedup": pytest.approx(5.0)}
    md = acc.markdown_table(rows)
    assert md.count("\n") == len(rows) + 1 and "| dt | mid |" in md
    with pytest.raises(ValueError):
        acc.comparison_table([_row("x", "a", 1, 1, 1, 1)])


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_comparison_table_on_real_runs(tmp_path, demo):
    """Two short demo-scene runs (base, and gran/hertz/history with 1 OpenMP thread) through the table."""
    probe = acc.Probe(sigma0=6.0, t_w=0.01, delta=1.0, modulation_time=0.035, creep_from=0.001)
    base = scene.with_overrides(demo, {"atwood.frequency": 200.0})
    pk = dem.prepare(base)
    variants = [acc.Variant("contact", "granular", 0, {}, "base", reference=True),
                acc.Variant("contact", "hertz/omp1", 1, {**HERTZ, "numerics.omp_threads": 1}, "base")]
    results = []
    for v in variants:
        res = acc.measure(acc.variant_scene(base, v), pk, tmp_path, probe, tag=v.name)
        assert not res["errors"], res["errors"]
        assert res["status_ramp"].startswith("complete (stopped")
        assert 3.0 < res["sigma_Y"] < 40.0
        assert math.isfinite(res["c1"]) and res["wall"] > 0 and res["ms_per_step"] > 0
        assert res["drift"]["n_periods"] >= 3 and math.isfinite(res["drift"]["gamma_dot_inf"])
        results.append(acc.result_record(v, res))
    rows = acc.comparison_table(results)
    assert [r["ok_all"] for r in rows][0] == "ref"
    assert rows[1]["dev_sigma_Y"] == pytest.approx((results[1]["sigma_Y"] - results[0]["sigma_Y"]) / results[0]["sigma_Y"])
    assert math.isfinite(rows[1]["speedup"])
    assert "hertz/omp1" in acc.markdown_table(rows)
