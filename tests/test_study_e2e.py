"""A tiny study with real LAMMPS runs, end to end: every product exists, is finite, and resumes."""

import json
import math

import h5py
import numpy as np
import pytest

from vane_dem import cli, storage, study
from vane_dem.errors import InputError

pytestmark = pytest.mark.lammps

TINY = ["--set", "study.sigma0=[2.0]", "--set", "study.points=[[0.2, 400.0]]", "--set", "study.t_w=0.005",
        "--set", "study.modulation_time=0.03", "--set", "study.threshold_sigma_max=40.0",
        "--set", "study.threshold_ramp_rate=2000.0"]


def _finite_numbers(obj, path="$"):
    if isinstance(obj, float):
        assert math.isfinite(obj), path
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _finite_numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _finite_numbers(v, f"{path}[{i}]")


def test_tiny_study_end_to_end_and_resume(tmp_path, capsys):
    out = tmp_path / "study"
    rc = cli.main(["study", "tiny", "--out", str(out), "--workers", "2", "--quiet", *TINY])
    assert rc == 0, capsys.readouterr().err
    for name in ("study.h5", "summary.json", "report.md", "fig2_strain.png", "fig3_rate.png", "fig_fit.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    runs = ["ramp", "creep_s2", "mod_s2_d0.2_f400"]
    for r in runs:
        assert storage.read_record(out / "runs" / f"{r}.h5").status.startswith("complete")
        header = (out / "csv" / f"{r}.csv").read_text().splitlines()[0]
        assert header == "time [s],torque [N m],angle [rad],shear_stress [Pa],shear_strain [1],shear_rate [1/s]"
    text = (out / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    s = json.loads(text)
    _finite_numbers(s)
    for k, units in (("sigma_Y", "Pa"), ("sigma_D", "Pa"), ("G", "Pa"), ("a", "1"), ("r", "1")):
        assert s[k]["units"] == units
        assert s[k]["value"] is not None and s[k]["value"] > 0, (k, s[k])
        assert "stderr" in s[k]
    assert 2.0 < s["sigma_Y"]["value"] < 40.0
    (p,) = s["points"]
    for k in ("sigma0", "delta", "freq", "R_sigma", "gamma_dot_inf", "gamma_dot_inf_ci", "eta_dem", "eta_pred", "ratio"):
        assert k in p, k
    assert p["R_sigma"] == pytest.approx(2 * (2 * math.pi * 400.0) * 0.2 / math.pi)
    lo, hi = p["gamma_dot_inf_ci"]
    assert lo <= p["gamma_dot_inf"] <= hi
    if p["ratio"] is None:
        assert p["ratio_reason"], "a null ratio must say why"
    else:
        assert p["ratio"] > 0
    if not p["resolved"]:
        assert "below what the run length can resolve" in (out / "report.md").read_text()
    with h5py.File(out / "study.h5", "r") as f:
        assert f.attrs["layout"] == "vane_dem_study" and f.attrs["layout_version"] == "1.0"
        assert set(runs) <= set(f["runs"])
        assert f["runs/ramp/timeseries/sigma"].attrs["units"] == "Pa"
        assert f["analysis/points/gamma_dot_inf"].attrs["units"] == "1/s"
        assert np.isfinite(f["fit"].attrs["G"])
        assert f["fit/curves/creep_s2/gamma_model"].shape == f["fit/curves/creep_s2/time"].shape

    # resume: a finished run is reused (untouched), an incomplete one reruns
    done = out / "runs" / "ramp.h5"
    mtime = done.stat().st_mtime_ns
    with h5py.File(out / "runs" / "creep_s2.h5", "r+") as f:
        f["status"][()] = "running"
    rc = cli.main(["study", "tiny", "--out", str(out), "--workers", "1", "--quiet", *TINY])
    assert rc == 0
    s2 = json.loads((out / "summary.json").read_text())
    assert s2["runs"]["ramp"]["reused"] and s2["runs"]["mod_s2_d0.2_f400"]["reused"]
    assert not s2["runs"]["creep_s2"]["reused"]
    assert done.stat().st_mtime_ns == mtime
    assert storage.read_record(out / "runs" / "creep_s2.h5").status == "complete"


def test_study_input_refused_before_running(tmp_path):
    with pytest.raises(InputError, match="study.sigma0"):
        study.load_study("tiny", {"study.sigma0": [], "study.points": [[0.1, 100.0]]})
    with pytest.raises(InputError, match="no \\[study\\] table"):
        study.load_study("tiny")
    with pytest.raises(InputError, match="whole periods"):
        study.load_study("tiny", {"study.sigma0": [2.0], "study.points": [[0.1, 100.0]], "study.modulation_time": 0.01})
    sc, spec = study.load_study("tiny", {"study.sigma0": [2.0], "study.points": [[1.0, 100.0]],
                                         "study.modulation_time": 0.1})
    with pytest.raises(InputError, match="atwood.immersion"):  # delta 1 Pa needs a bigger tank in the tiny scene
        study.plan(sc, spec)
    assert cli.main(["study", "tiny", "--out", str(tmp_path / "x"), "--set", "study.bogus=1",
                     "--set", "study.sigma0=[2.0]", "--set", "study.points=[[0.1,100.0]]"]) == 2
