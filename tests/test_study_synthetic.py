"""The whole study without LAMMPS, through the runner hook: records of a known model give its answers back.

:class:`synthetic_runner.SyntheticRunner` writes a ramp that yields at a known
sigma_Y and creep / modulated records of the simple fluidity model (G, a, r
known).  The study must find sigma_Y to one sample's stress step, each
modulated point's drift must bracket the model's exact periodic mean strain
rate, and the fit must give G, a and r back.
"""

import math
import shutil

import h5py
import pytest

from vane_dem import storage, study
from vane_dem.fluidity import steady, stress, theory
from study_helpers import summary_differences
from synthetic_runner import DEMO_PLAIN, SyntheticRunner

# two mean stresses, two points whose triangle corners fall on the samples (quarter periods of 2.5 ms and 1 ms)
OVERRIDES = {**DEMO_PLAIN, "study.sigma0": [4.0, 6.0], "study.points": [[0.5, 100.0], [1.0, 250.0]], "study.replicas": 1,
             "study.delta_fraction": False}


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    sc, spec = study.load_study("demo", OVERRIDES)
    runner = SyntheticRunner()
    top = tmp_path_factory.mktemp("synthetic") / "study"
    # one packing is the study's one replica: its own products are in replicas/r00
    summary = study.run_study(sc, spec, top, runner=runner, workers=2, progress=False).replica(0).as_json()
    return sc, spec, runner, top / "replicas" / "r00", summary


def test_every_run_went_through_the_runner(synthetic):
    sc, spec, runner, out, s = synthetic
    names = [r.name for r in study.plan_runs(sc, spec)]
    assert list(s["runs"]) == names
    for name in names:
        assert s["runs"][name] == {"reused": False, "ok": True, "wall_s": s["runs"][name]["wall_s"], "error": None}
        rec = storage.read_record(out / "runs" / f"{name}.h5")
        assert rec.status.startswith("complete") and rec.meta["synthetic"]["G"] == runner.G


def test_threshold_is_the_synthetic_one_to_the_sampling_resolution(synthetic):
    sc, spec, runner, _, s = synthetic
    step = spec.threshold_ramp_rate * sc.sampling.interval  # stress between two ramp samples, Pa
    assert runner.sigma_Y <= s["sigma_Y"]["value"] < runner.sigma_Y + step
    assert s["sigma_Y"]["stderr"] == pytest.approx(step / math.sqrt(12))


def test_fit_recovers_the_model(synthetic):
    _, _, runner, _, s = synthetic
    m = runner.model
    for k, true in (("G", m.G), ("a", m.a), ("r", m.r), ("sigma_D", m.sigma_D)):
        assert s[k]["value"] == pytest.approx(true, rel=0.02), k
    assert s["fit"]["converged"] and s["fit"]["chi2_red"] < 2  # the model describes its own records to the noise
    assert set(s["fit"]["f0_groups"]) == {"s4", "s6"}


def test_drift_brackets_the_exact_periodic_mean(synthetic):
    _, _, runner, _, s = synthetic
    assert len(s["points"]) == 4 and s["unresolved_points"] == 0
    for p in s["points"]:
        exact = steady.steady_state(runner.model, stress.Triangle(p["sigma0"], p["delta"], p["freq"]))
        lo, hi = p["gamma_dot_inf_ci"]
        assert lo <= exact.gamma_dot_mean <= hi, (p["name"], p["gamma_dot_inf_ci"], exact.gamma_dot_mean)
        assert p["resolved"] and p["eta_dem"] == p["sigma0"] / p["gamma_dot_inf"]
        # corners on the samples: the recorded RMS stress rate is the triangle's 4 delta f
        assert p["sigma_dot_rms"] == pytest.approx(4 * p["delta"] * p["freq"], rel=1e-9)
        # the prediction with the freely fitted parameters is the one with the true ones, to the fit's accuracy
        pred = theory.predict(runner.G, runner.sigma_D, p["sigma0"], p["sigma_dot_rms"])
        assert p["eta_pred_free"] == pytest.approx(pred.eta, rel=0.02)
        # eta_pred itself comes from the fit with G held at the lock-in modulus, which at these large modulations
        # (delta / sigma0 up to 0.25) is 0.78-0.95 G: the fluidity oscillates within each cycle, so the response
        # is not a Maxwell element's; sigma_D absorbs most of it (measured: eta_pred 2.7 % low)
        assert p["eta_pred"] == pytest.approx(pred.eta, rel=0.05)
        assert p["ratio"] == pytest.approx(p["eta_dem"] / p["eta_pred"], rel=1e-12)
        assert p["creep_baseline"]["gamma_dot"] < p["gamma_dot_inf"]  # the modulation, not the creep, drives it


def test_creep_and_fig3_lines(synthetic):
    _, _, runner, _, s = synthetic
    for c in s["creep"]:
        # log creep of the model: gamma ~ s gamma_c / (a (1 - s^2)) ln t with s = sigma0 / sigma_D
        sr = c["sigma0"] / runner.sigma_D
        assert c["log_creep"]["c1"] == pytest.approx(c["sigma0"] / (runner.G * runner.a * (1 - sr**2)), rel=0.1)
    assert set(s["fig3_lines"]) == {"4", "6"}
    for key, line in s["fig3_lines"].items():
        p1, p2 = (p for p in s["points"] if f"{p['sigma0']:g}" == key)
        # a weighted line through two points passes through both
        slope = (p2["gamma_dot_inf"] - p1["gamma_dot_inf"]) / (p2["R_sigma"] - p1["R_sigma"])
        assert line["slope"] == pytest.approx(slope, rel=1e-6)


def test_rerun_reuses_every_record_and_gives_the_same_study(synthetic):
    sc, spec, runner, out, s = synthetic
    s2 = study.run_study(sc, spec, out.parents[1], runner=runner, workers=2, progress=False).replica(0).as_json()
    assert all(v["reused"] for v in s2["runs"].values())
    assert summary_differences(s, s2) == []


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_a_folder_of_the_old_one_packing_layout_is_moved_and_its_records_reused(synthetic, tmp_path, capsys):
    sc, spec, runner, out, s = synthetic
    old = tmp_path / "old"
    shutil.copytree(out, old)  # what vane_dem < 0.2 left: one packing's products at the top, records in runs/
    top = study.run_study(sc, spec, old, runner=runner, workers=1, progress=True)
    assert "had the one-packing layout" in capsys.readouterr().err
    assert sorted(p.name for p in (old / "replicas" / "r00" / "runs").glob("*.h5")) == sorted(
        p.name for p in (out / "runs").glob("*.h5"))
    assert not (old / "runs").exists() and all(v.reused for v in top.runs.values())
    assert summary_differences(s, top.replica(0).as_json()) == []


def test_a_failed_run_is_reported_and_the_rest_analysed(tmp_path):
    sc, spec = study.load_study("demo", {**OVERRIDES, "study.sigma0": [4.0]})
    runner = SyntheticRunner(fail_freq=250.0)
    top = study.run_study(sc, spec, tmp_path, runner=runner, workers=1, progress=False)
    assert top.failed_runs == ["r00/mod_s4_d1_f250"]
    s = top.replica(0).as_json()
    rep = tmp_path / "replicas" / "r00"
    bad = "mod_s4_d1_f250"
    assert s["runs"][bad] == {"reused": False, "ok": False, "wall_s": s["runs"][bad]["wall_s"],
                              "error": "RunError: synthetic failure at 250 Hz"}
    good, failed = s["points"]
    assert failed["status"] == "failed" and failed["reason"] == "run failed: RunError: synthetic failure at 250 Hz"
    assert failed["gamma_dot_inf"] is None and failed["ratio"] is None and failed["ratio_reason"]
    assert good["status"] == "complete" and good["resolved"]
    assert s["G"]["value"] == pytest.approx(runner.G, rel=0.05)
    assert s["fig3_lines"] == {}  # one complete point at sigma0 = 4 Pa: no line
    assert "run failed: RunError: synthetic failure at 250 Hz" in (rep / "report.md").read_text()
    with h5py.File(rep / "study.h5", "r") as f:
        assert f[f"runs/{bad}"].attrs["status"] == "missing or incomplete"
