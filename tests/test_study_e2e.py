"""A tiny study with real LAMMPS runs, end to end: the products hold what the analysis gives on the records.

Every number checked here is recomputed from the run records with the
analysis functions themselves (threshold, log creep, drift, secular-drift
prediction), and every point's state is checked against its numbers.
"""

import json
import math

import h5py
import numpy as np
import pytest

import vane_dem
from vane_dem import cli, export, storage, study
from vane_dem.measure import creep, threshold
from vane_dem.dem import drive
from vane_dem.errors import InputError
from vane_dem.fluidity import theory
from vane_dem.scene import parse_override
from study_helpers import TINY, copy_study, local_tiny_study, read_summary, summary_differences

pytestmark = pytest.mark.lammps

RUNS = ["ramp", "creep_s2", "mod_s2_d0.2_f400"]


def _tiny():
    overrides = dict(parse_override(TINY[i + 1]) for i in range(0, len(TINY), 2))
    sc, spec = study.load_study("tiny", overrides)
    return sc, spec, {r.name: r for r in study.plan_runs(sc, spec)}


def _finite_numbers(obj, path="$"):
    if isinstance(obj, float):
        assert math.isfinite(obj), path
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _finite_numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _finite_numbers(v, f"{path}[{i}]")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny study's one packing: its records and products (replicas/r00 of the study folder)."""
    return local_tiny_study(tmp_path_factory) / "replicas" / "r00"


def test_every_study_folder_has_the_same_top_files(tiny):
    top = tiny.parents[1]
    for name in ("study.h5", "summary.json", "report.md", "points.csv"):
        assert (top / name).is_file() and (top / name).stat().st_size > 0, name
    s = vane_dem.read_study(top)
    assert s.kind == "study" and s.replicas == 1 and s.replica_list[0].folder == "replicas/r00"
    rep = s.replica(0)
    assert rep.kind == "replica" and rep.path == tiny and rep.sigma_Y.value == s.replica_list[0].sigma_Y
    assert s.layout_version == rep.layout_version == "2.1"
    header, row = (top / "points.csv").read_text().splitlines()
    assert header.startswith("name,sigma0_level [1],delta_level [1],sigma0 [Pa]") and row.startswith(
        s.points[0].name + ",")
    with h5py.File(top / "study.h5", "r") as f:
        assert json.loads(f["summary"].attrs["json"]) == s.as_json()
        assert f["points/freq"][0] == s.points[0].freq and f["points/freq"].attrs["units"] == "Hz"
        # the replica's own study.h5, through the external link
        assert f["replicas/r00/analysis/points/freq"][0] == rep.points[0].freq


def test_products_exist_with_units(tiny):
    for name in ("study.h5", "summary.json", "report.md", "fig2_strain.png", "fig3_rate.png", "fig_fit.png"):
        assert (tiny / name).is_file() and (tiny / name).stat().st_size > 0, name
    for r in RUNS:
        assert storage.read_record(tiny / "runs" / f"{r}.h5").status.startswith("complete")
        lines = (tiny / "csv" / f"{r}.csv").read_text().splitlines()
        header = next(ln for ln in lines if not ln.startswith("# "))
        assert header == ",".join(name for name, _, _ in export.COLUMNS)  # the rheometer table of vane-dem export
        assert "# seed: " + str(storage.read_record(tiny / "runs" / f"{r}.h5").meta["seed"]) in lines
    text = (tiny / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    s = read_summary(tiny)
    _finite_numbers(s)
    for k, units in (("sigma_Y", "Pa"), ("sigma_D", "Pa"), ("G", "Pa"), ("a", "1"), ("r", "1")):
        assert s[k]["units"] == units and set(s[k]) >= {"value", "stderr"}, (k, s[k])
    (p,) = s["points"]
    assert p["units"] == {"sigma0": "Pa", "delta": "Pa", "freq": "Hz", "R_sigma": "Pa/s", "gamma_dot_inf": "1/s",
                          "eta_dem": "Pa s", "eta_pred": "Pa s", "ratio": "1", "sigma_dot_rms": "Pa/s"}
    assert set(s["runs"]) == set(RUNS) and all(v["ok"] and not v["reused"] for v in s["runs"].values())


def test_summary_numbers_are_the_analysis_of_the_records(tiny):
    sc, spec, runs = _tiny()
    s = read_summary(tiny)
    rec = {r: storage.read_record(tiny / "runs" / f"{r}.h5") for r in RUNS}
    # sigma_Y: the ramp's stress where gamma first exceeds the threshold strain, to the sampling resolution
    assert s["sigma_Y"]["value"] == threshold.threshold_stress(rec["ramp"], spec.threshold_strain)
    assert s["sigma_Y"]["stderr"] == pytest.approx(spec.threshold_ramp_rate * sc.sampling.interval / math.sqrt(12))
    assert 2.0 < s["sigma_Y"]["value"] < spec.threshold_sigma_max
    (c,) = s["creep"]
    t, g = rec["creep_s2"]["time"], rec["creep_s2"]["gamma"]
    assert c["log_creep"] == creep.log_creep(t, g, runs["creep_s2"].scene.ramp_time).as_dict()
    assert c["gamma_end"] == g[-1]
    (p,) = s["points"]
    run = runs["mod_s2_d0.2_f400"]
    t, g, sig = (rec[run.name][k] for k in ("time", "gamma", "sigma"))
    t_m = drive.modulation_start(run.scene)
    de = creep.drift_rate(t, g, t_m, 1.0 / run.freq, t_end=t_m + spec.modulation_time, seed=run.scene.seed)
    assert p["drift"] == de.as_dict()
    assert (p["gamma_dot_inf"], p["gamma_dot_inf_stderr"], p["gamma_dot_inf_ci"]) == (de.gamma_dot_inf, de.stderr,
                                                                                      list(de.ci))
    assert p["R_sigma"] == pytest.approx(2 * (2 * math.pi * 400.0) * 0.2 / math.pi)
    # the RMS stress rate over the whole modulation periods of the record
    n = math.floor(spec.modulation_time * run.freq + 1e-9)
    sel = (t >= t_m - 1e-12) & (t <= t_m + n / run.freq + 1e-12)
    w, rate = np.diff(t[sel]), np.diff(sig[sel]) / np.diff(t[sel])
    assert p["sigma_dot_rms"] == pytest.approx(math.sqrt(np.sum(w * rate**2) / np.sum(w)), rel=1e-12)
    # the prediction is the secular-drift law with the summary's own fit with G held at the lock-in modulus ...
    fx = s["fit_fixed_G"]
    assert fx["fixed"] == ["G"] and fx["G"]["value"] == pytest.approx(s["G_lockin"]["value"], rel=1e-12)
    pred = theory.predict(fx["G"]["value"], fx["sigma_D"]["value"], p["sigma0"], p["sigma_dot_rms"])
    assert (p["eta_pred"], p["gamma_dot_inf_pred"], p["regime_pred"]) == (pred.eta, pred.gamma_dot_inf, pred.regime)
    # ... and the free fit's beside it
    G, sD = s["G"]["value"], s["sigma_D"]["value"]
    assert p["eta_pred_free"] == theory.predict(G, sD, p["sigma0"], p["sigma_dot_rms"]).eta
    assert sD == pytest.approx(G * math.sqrt(s["a"]["value"] / s["r"]["value"]), rel=1e-9)
    assert set(s["fit"]["f0"]) == {"creep_s2", run.name}
    assert s["fit"]["start"]["sigma_D0"] == max(s["sigma_Y"]["value"], 1.5 * 2.0)


def test_point_state_agrees_with_its_numbers(tiny):
    s = read_summary(tiny)
    report = (tiny / "report.md").read_text()
    (p,) = s["points"]
    lo, hi = p["gamma_dot_inf_ci"]
    assert p["status"] == "complete" and lo <= p["gamma_dot_inf"] <= hi
    assert p["resolved"] == (lo > 0) == (p["eta_dem"] is not None) == ("eta_dem_reason" not in p)
    assert p["eta_dem"] == (p["sigma0"] / p["gamma_dot_inf"] if p["resolved"] else None)
    assert p.get("eta_dem_lower_bound") == (None if p["resolved"] else p["sigma0"] / hi if hi > 0 else None)
    sD = (s["fit_fixed_G"] or s)["sigma_D"]["value"]  # of the fit that predicts
    assert (p["eta_pred"] is None) == (p["regime_pred"] == "flow") == (p["sigma0"] >= sD)
    both = p["eta_dem"] is not None and p["eta_pred"] is not None
    assert p["ratio"] == (p["eta_dem"] / p["eta_pred"] if both else None)
    assert (p["ratio"] is None) == bool(p.get("ratio_reason"))
    assert s["unresolved_points"] == int(not p["resolved"])
    assert ("below what the run length can resolve" in report) == (not p["resolved"])
    assert f"| {p['sigma0']:g} | {p['delta']:g} | {p['freq']:g} | {p['R_sigma']:.3g} | {p['gamma_dot_inf']:.3g} ±" in report


def test_study_h5_holds_the_records_and_the_summary(tiny):
    s = read_summary(tiny)
    with h5py.File(tiny / "study.h5", "r") as f:
        assert f.attrs["layout"] == "vane_dem_study" and f.attrs["layout_version"] == "1.1"
        assert set(f["runs"]) == set(RUNS)
        for r in RUNS:
            rec = storage.read_record(tiny / "runs" / f"{r}.h5")
            for k, v in rec.timeseries.items():
                np.testing.assert_array_equal(f[f"runs/{r}/timeseries/{k}"][()], v)
                assert f[f"runs/{r}/timeseries/{k}"].attrs["units"] == rec.units[k]
        assert summary_differences(json.loads(f["summary"].attrs["json"]), s) == []
        assert f["analysis/points/gamma_dot_inf"].attrs["units"] == "1/s"
        assert f["analysis/points/gamma_dot_inf"][0] == s["points"][0]["gamma_dot_inf"]
        assert f["fit"].attrs["G"] == s["G"]["value"] and f["fit"].attrs["sigma_D"] == s["sigma_D"]["value"]
        for r in ("creep_s2", "mod_s2_d0.2_f400"):
            assert f[f"fit/curves/{r}/gamma_model"].shape == f[f"fit/curves/{r}/time"].shape
            assert np.all(np.isfinite(f[f"fit/curves/{r}/gamma_model"][()]))


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_resume_reruns_only_the_unfinished_run_and_gives_the_same_summary(tiny, tmp_path):
    top = copy_study(tiny.parents[1], tmp_path / "study")
    out = top / "replicas" / "r00"
    done = out / "runs" / "ramp.h5"
    mtime = done.stat().st_mtime_ns
    with h5py.File(out / "runs" / "creep_s2.h5", "r+") as f:
        f["status"][()] = "running"
    assert cli.main(["study", "tiny", "--out", str(top), "--workers", "1", "--quiet", *TINY]) == 0
    s2 = read_summary(out)
    assert s2["runs"]["ramp"]["reused"] and s2["runs"]["mod_s2_d0.2_f400"]["reused"]
    assert not s2["runs"]["creep_s2"]["reused"]
    assert done.stat().st_mtime_ns == mtime
    assert storage.read_record(out / "runs" / "creep_s2.h5").status == "complete"
    # one rank is deterministic: the rerun hold is the same record, so the study is the same
    assert summary_differences(read_summary(tiny), s2) == []


def test_study_input_refused_before_running(tmp_path):
    with pytest.raises(InputError, match="study.sigma0"):
        study.load_study("tiny", {"study.sigma0": [], "study.points": [[0.1, 100.0]]})
    with pytest.raises(InputError, match="no \\[study\\] table"):
        study.load_study("tiny")
    with pytest.raises(InputError, match="whole periods"):
        study.load_study("tiny", {"study.sigma0": [2.0], "study.points": [[0.1, 100.0]], "study.modulation_time": 0.01})
    with pytest.raises(InputError, match="study.events_lag"):
        study.load_study("tiny", {"study.sigma0": [2.0], "study.points": [[0.1, 400.0]],
                                  "study.modulation_time": 0.03, "study.events_lag": True})
    sc, spec = study.load_study("tiny", {"study.sigma0": [2.0], "study.points": [[1.0, 100.0]],
                                         "study.modulation_time": 0.1})
    with pytest.raises(InputError, match="atwood.immersion"):  # delta 1 Pa needs a bigger tank in the tiny scene
        study.plan_runs(sc, spec)
    assert cli.main(["study", "tiny", "--out", str(tmp_path / "x"), "--set", "study.bogus=1",
                     "--set", "study.sigma0=[2.0]", "--set", "study.points=[[0.1,100.0]]"]) == 2
