"""A study over replicas, end to end through the runner hook, with known answers (no LAMMPS).

The synthetic packings differ from seed to seed (G, sigma_D and sigma_Y scaled
alike by ~20 %); relative stresses cancel that, so the letter's model must
come out agreeing with every claim, and a population with arrested packings
must show them as such.
"""

import json
import time

import pytest

import vane_dem
from vane_dem import study
from vane_dem.measure import replicas as rp
from vane_dem.study import replicated
from vane_dem.study.judging import verdict as vd
from synthetic_runner import DEMO_PLAIN, ScatteredRunner

# small modulations, where the letter's leading order holds: the exact model's own drift exponent in delta is
# 1.05 at delta/sigma0 = 0.05..0.2 and s = 0.43, 1.13 at s = 0.61, but 1.002 at 0.01..0.02 (steady_state)
LEVELS = [0.25, 0.4]
POINTS = [[0.01, 100.0], [0.04, 100.0], [0.04, 250.0]]  # delta / sigma0, Hz
OVERRIDES = {**DEMO_PLAIN, "study.sigma0_fraction": LEVELS, "study.points": POINTS, "study.delta_fraction": True,
             "study.replicas": 3, "study.threshold_sigma_max": 40.0,
             # a long hold first: its log-creep rate, the noise floor, has decayed when the modulation starts
             "study.t_w": 0.2,
             # each replica's sigma_D measured by bisection on holds: the fit-free eta_pred takes it
             "study.sigma_D_probes": 5}


def _run(tmp_path, runner, **over):
    sc, spec = study.load_study("demo", {**OVERRIDES, **over})
    out = tmp_path / "study"
    t0 = time.perf_counter()
    summary = study.run_study(sc, spec, out, runner=runner, workers=2, progress=False, figure_formats=()).as_json()
    return sc, spec, out, summary, time.perf_counter() - t0


@pytest.fixture(scope="module")
def letter(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("replicas"), ScatteredRunner())


def test_replicas_have_their_own_seed_sigma_y_and_stress(letter):
    sc, spec, out, s, wall = letter
    runner = ScatteredRunner()
    assert s["replicas"] == 3  # wall: 20-33 s on the shared 2 cores (not asserted: load-dependent)
    seeds = [r["seed"] for r in s["replica_list"]]
    assert seeds[0] == sc.seed and len(set(seeds)) == 3 and seeds == [replicated.replica_seed(sc.seed, k) for k in range(3)]
    for r in s["replica_list"]:
        true_y = runner.for_seed(r["seed"]).sigma_Y
        step = spec.threshold_ramp_rate * sc.sampling.interval
        assert true_y <= r["sigma_Y"] < true_y + step
        sub = json.loads((out / r["folder"] / "summary.json").read_text())
        assert sorted({p["sigma0"] for p in sub["points"]}) == pytest.approx([f * r["sigma_Y"] for f in LEVELS])
        assert {round(p["delta"] / p["sigma0"], 9) for p in sub["points"]} == {0.01, 0.04}


def test_the_letters_model_agrees_with_every_claim(letter):
    _, spec, out, s, _ = letter
    v = s["verdict"]
    assert list(v) == list(vd.CLAIMS)
    for name, c in v.items():
        assert c["status"] == "agrees", (name, c)
        assert set(c) == {"estimate", "ci", "expected", "status", "n_runs", "why"}
    # the leading order is what the letter predicts; the exact model and the fit differ from it by ~1 %
    lo, hi = v["eta_ratio_fit"]["ci"]
    assert 0.97 < lo <= v["eta_ratio_fit"]["estimate"] <= hi < 1.03
    # without a fit: 1.05 [1.00, 1.11] here -- the measured sigma_D is known to the bisection's resolution (+-2 % at
    # five probes) and the lock-in |G*|^2/G' is the model's G only to a few per cent
    lo, hi = v["eta_ratio"]["ci"]
    assert 0.95 < lo <= v["eta_ratio"]["estimate"] <= hi < 1.15
    for p in s["points"]:
        assert p["n_replicas"] == 3 and p["fraction_drifting"] == 1.0 and p["states"]["drifting"] == 3
        assert p["strain_per_cycle_ci"][0] <= p["strain_per_cycle"] <= p["strain_per_cycle_ci"][1]
        assert p["eta_dem_ci"][0] <= p["eta_dem"] <= p["eta_dem_ci"][1]
        spc = [r["gamma_dot_inf"] / p["freq"] for r in p["runs"] if r["state"] == "drifting"]
        assert p["drifting_replicas_needed"] == rp.replicas_for_width(spc, spec.target_ci)
    need = s["replicas_for_target"]
    assert need["target"] == spec.target_ci and need["replicas"] == max(need["per_point"].values())
    assert f"about {need['replicas']} (point `{need['point']}`" in (out / "report.md").read_text()
    read = vane_dem.read_study(letter[2]).verdict  # the typed reader sees the same verdict
    assert [(k, c.status) for k, c in read.items()] == [(k, c["status"]) for k, c in v.items()]
    g = s["G_inphase"]
    assert g["n_replicas"] == 3 and g["units"] == "Pa" and g["ci"][0] <= g["value"] <= g["ci"][1]


def test_each_replica_fits_with_G_fixed_to_its_own_in_phase_modulus(letter):
    """G' of the lock-in is the synthetic packing's G; with G held there the fit finds its sigma_D, and eta_pred
    comes from that fit."""
    _, _, out, s, _ = letter
    runner = ScatteredRunner()
    for r in s["replica_list"]:
        true = runner.for_seed(r["seed"])
        sub = json.loads((out / r["folder"] / "summary.json").read_text())
        gi = sub["G_inphase"]  # G' is below G: the fluidity during the modulation is not negligible against omega
        assert 0.9 * true.G < gi["value"] < true.G and gi["ci"][0] <= gi["value"] <= gi["ci"][1]
        gl = sub["G_lockin"]  # the Maxwell modulus |G*|^2 / G': closer to G (measured 2.8 % low here), never below G'
        assert 0.95 * true.G < gl["value"] < true.G and gl["value"] >= gi["value"]
        fx = sub["fit_fixed_G"]
        assert fx["fixed"] == ["G"] and fx["G"]["value"] == pytest.approx(gl["value"], rel=1e-9)
        assert fx["sigma_D"]["value"] == pytest.approx(true.sigma_D, rel=0.05)
        lo, hi = fx["sigma_D_profile"]["ci"]
        assert lo is not None and hi is not None and lo < fx["sigma_D"]["value"] < hi
        assert sub["fit_comparison"]["eta_pred_from"] == "fit_fixed_G"
        for p in sub["points"]:
            assert "eta_pred_free" in p
    cmp_ = s["fit_comparison"]
    assert cmp_["eta_pred_from"] == "fit_fixed_G" and cmp_["G_free_over_G_lockin"]["n_replicas"] == 3
    assert s["fit_fixed_G"]["sigma_D"]["value"] > 0


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_arrested_replicas_are_counted_not_averaged(tmp_path):
    sc, _ = study.load_study("demo", OVERRIDES)
    arrested = (replicated.replica_seed(sc.seed, 1),)
    _, _, _, s, _ = _run(tmp_path, ScatteredRunner(arrested_seeds=arrested), **{"study.points": POINTS[:2]})
    for p in s["points"]:
        assert p["states"]["arrested"] == 1 and p["states"]["drifting"] == 2
        assert p["fraction_drifting"] == pytest.approx(2 / 3)
        # each run's own state is kept, by replica: the arrested one is the replica with the arrested seed
        states = {r["replica"]: r["state"] for r in p["runs"]}
        assert states == {0: "drifting", 1: "arrested", 2: "drifting"}
        assert all(r["excess"][1] <= r["excess"][0] <= r["excess"][2] for r in p["runs"])
        lo, hi = p["fraction_drifting_ci"]
        assert lo < 2 / 3 < hi


def test_the_letter_scene_is_the_issue_s_design():
    from vane_dem import scene

    sc, spec = study.load_study("letter")
    t_i = scene.derive(sc).inertial_time
    levels, pts = spec.levels(), spec.points
    assert spec.replicas >= 3 and len(levels) >= 3 and spec.relative and spec.delta_fraction
    f0 = pts[0][1]
    deltas = [d for d, f in pts if f == f0]
    assert max(deltas) / min(deltas) >= 4 and min(deltas) <= 0.03
    d0 = sorted({d for d, f in pts if f != f0})[0]
    freqs = [f for d, f in pts if d == d0]
    assert max(freqs) / min(freqs) >= 4
    assert all(1 / f >= 3 * t_i for _, f in pts)            # quasi-static: periods >= 3 inertial times
    assert all(spec.modulation_time * f >= 8 for _, f in pts)  # the first segment: the drift estimate's minimum
    assert spec.segmented and spec.max_periods >= 32            # undecided runs are lengthened up to 32 periods
    for _, f in pts:  # the triangle's corners fall on samples
        quarter = 0.25 / f / sc.sampling.interval
        assert abs(quarter - round(quarter)) < 1e-9


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_a_one_packing_study_says_unresolved_and_carries_its_provenance(tmp_path):
    over = {"study.replicas": 1, "study.points": POINTS[:2]}
    _, _, out, s, _ = _run(tmp_path, ScatteredRunner(), **over)
    assert s["replicas"] == 1 and list(s["verdict"]) == list(vd.CLAIMS)
    assert all(c["status"] == "unresolved" for c in s["verdict"].values())  # one packing: no scatter, no verdict
    p = s["provenance"]
    assert p["scene"]["name"] == "demo" and "[study]" in p["scene"]["text"] and p["packages"]["numpy"]
    # the report leads with the fit-free headline, then the verdict (every claim unresolved)
    lines = (out / "report.md").read_text().splitlines()
    assert lines[2] == "## Headline (fit-free)" and lines.index("## Verdict") > 2


def test_a_replica_whose_points_cannot_be_driven_is_said_at_once_and_reported(tmp_path, capsys):
    # the tank's amplitude a point needs is known only from the replica's own sigma_Y: the ramp runs, then
    # planning refuses -- and says so on stderr before the study goes on, not only in the report
    over = {"study.replicas": 2, "study.points": [[0.9, 100.0]], "atwood.immersion": 2e-5, "atwood.amplitude": 1e-5}
    sc, spec = study.load_study("demo", {**OVERRIDES, **over})
    s = study.run_study(sc, spec, tmp_path / "study", runner=ScatteredRunner(), workers=1, progress=True,
                        figure_formats=()).as_json()
    err = capsys.readouterr().err
    for k, r in enumerate(s["replica_list"]):
        assert r["sigma_Y"] is None and "atwood.immersion" in r["reason"]
        assert f"replica r{k:02d} has no plan: {r['reason']}" in err
