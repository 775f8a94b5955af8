"""Issue 6 in the study: grain dumps of real runs -> rearrangement rate, maps and its correlation with the fitted f(t)."""

import json
import math
import shutil

import numpy as np
import pytest
from scipy import stats

import vane_dem
from vane_dem import cli, storage
from vane_dem.study import schema
from vane_dem.measure.rearrangements import Rearrangements, Shell

pytestmark = pytest.mark.lammps

# the tiny study of test_study_e2e, with grain dumps every 0.5 ms and a low event threshold (the tiny cell
# at 2 Pa hardly rearranges: the test is the plumbing, not the physics)
TINY = ["--set", "study.sigma0=[2.0]", "--set", "study.points=[[0.2, 400.0]]", "--set", "study.t_w=0.005",
        "--set", "study.modulation_time=0.03", "--set", "study.threshold_sigma_max=40.0",
        "--set", "study.threshold_ramp_rate=2000.0", "--set", "sampling.dump_interval=0.0005",
        "--set", "study.events_threshold=1e-5"]


def _correlation_of_reported_series(entry):
    """Pearson r, k of f = k rate and the sample count, from an entry's ``times``, ``rate``, ``fluidity`` and window.

    Independent of :func:`correlate_with_fluidity`: each window's mean fluidity is the exact integral of the
    piecewise-linear f over (t - tau, t] (the samples inside plus the interpolated ends), by np.trapezoid.
    """
    t = np.array([np.nan if v is None else v for v in entry["times"]], dtype=float)
    rate = np.array([np.nan if v is None else v for v in entry["rate"]], dtype=float)
    tf, f = np.asarray(entry["fluidity"]["times"], dtype=float), np.asarray(entry["fluidity"]["f"], dtype=float)
    tau = entry["analysis"]["window_s"]
    ok = np.isfinite(t) & np.isfinite(rate) & (t - tau >= tf[0]) & (t <= tf[-1])
    fw = []
    for b in t[ok]:
        inner = (tf > b - tau) & (tf < b)
        x = np.concatenate([[b - tau], tf[inner], [b]])
        fw.append(np.trapezoid(np.interp(x, tf, f), x) / tau)
    x, y = rate[ok], np.asarray(fw)
    return float(stats.pearsonr(x, y)[0]), float(x @ y / (x @ x)), int(ok.sum())


def test_engine_dump_is_grains_only_and_readable(tmp_path):
    out = tmp_path / "x.h5"
    assert cli.main(["run", "tiny", "--set", "sampling.dump_interval=0.001", "--out", str(out), "--quiet"]) == 0
    dump = out.with_suffix(".dump")
    lines = dump.read_text().splitlines()
    n_grains = storage.read_record(out).meta["packing"]["n_grains"]
    assert lines[lines.index("ITEM: NUMBER OF ATOMS") + 1] == str(n_grains)  # the grains, no vane spheres
    header = next(line for line in lines if line.startswith("ITEM: ATOMS"))
    assert header == "ITEM: ATOMS id type x y z"
    rec = storage.read_record(out)
    a = Rearrangements.from_dump(dump, timestep=rec.meta["run"]["dt"], selection="type 1", diameter=2e-4,
                                 shell=Shell(r_in=4e-4, r_out=9e-4, z_lo=0.0, z_hi=1.4e-3), lag=1).run()
    assert len(a.results.times) == 11 and np.all(np.isfinite(a.results.rate[1:]))


def test_engine_writes_no_dump_by_default(tmp_path):
    out = tmp_path / "y.h5"
    assert cli.main(["run", "tiny", "--set", "protocol.t_w=0.002", "--out", str(out), "--quiet"]) == 0
    assert not out.with_suffix(".dump").exists()


@pytest.fixture(scope="module")
def tiny_events(tmp_path_factory):
    """The tiny study with dumps and a fixed threshold: its one packing's folder."""
    out = tmp_path_factory.mktemp("events") / "study"
    assert cli.main(["study", "tiny", "--out", str(out), "--workers", "1", "--quiet", *TINY]) == 0
    return out / "replicas" / "r00"


def test_tiny_study_with_dumps_reports_rearrangements(tiny_events):
    out = tiny_events
    s = json.loads((out / "summary.json").read_text())
    rea = {e["name"]: e for e in s["rearrangements"]}
    assert set(rea) == {"creep_s2", "mod_s2_d0.2_f400"}
    typed = vane_dem.read_study(out)  # read back strictly into the typed tree, every entry as written
    assert typed.as_json()["rearrangements"] == s["rearrangements"]
    assert all(isinstance(e.threshold, schema.EventThreshold) and e.threshold.basis == "fixed"
               and isinstance(e.analysis, schema.EventAnalysis) for e in typed.rearrangements)
    text = (out / "report.md").read_text()
    assert "## Rearrangements" in text
    assert (out / "fig_events_rate.png").stat().st_size > 0
    for name, e in rea.items():
        assert e["status"] == "complete", e
        assert (out / e["maps_figure"]).stat().st_size > 0
        assert e["analysis"]["n_windows"] > 10
        assert len(e["times"]) == len(e["rate"])
        assert all(math.isfinite(v) and v >= 0 for v in e["rate"] if v is not None)
        assert all(math.isfinite(v) and v >= 0 for v in e["fluidity"]["f"])
        c = e["correlation"]
        assert c is not None, e.get("correlation_reason")
        for k in ("pearson_r", "k", "k_stderr", "n", "n_effective"):
            assert c[k] is not None and math.isfinite(c[k]), (name, k, c)
        # the reported correlation is that of the reported series: recomputed here from summary.json alone
        r_ind, k_ind, n_ind = _correlation_of_reported_series(e)
        assert c["n"] == n_ind, (name, c["n"], n_ind)
        assert c["pearson_r"] == pytest.approx(r_ind, rel=1e-9, abs=1e-12), (name, c["pearson_r"], r_ind)
        assert c["k"] == pytest.approx(k_ind, rel=1e-9), (name, c["k"], k_ind)
        assert f"fig_events_{name}.png" in text


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_the_default_threshold_is_each_levels_hold_tail(tiny_events, tmp_path, capsys):
    """``events_threshold = "hold"``: the D2min the hold exceeds in a share events_tail of its windows after the load."""
    from vane_dem.measure.d2min import tail_threshold

    top = tmp_path / "study"
    shutil.copytree(tiny_events.parents[1], top)
    out = top / "replicas" / "r00"
    k = TINY.index("study.events_threshold=1e-5")
    fixed = TINY[:k - 1] + TINY[k + 1:]
    # the same runs, analysed again (nothing reruns: the threshold is not part of a run)
    assert cli.main(["study", "tiny", "--out", str(top), "--workers", "1", *fixed, "--set", "study.events_tail=0.01"]) == 0
    assert "0 to run" in capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    assert s["study"]["events_threshold"] == "hold" and s["study"]["events_tail"] == 0.01
    rea = {e["name"]: e for e in s["rearrangements"]}
    hold, mod = rea["creep_s2"], rea["mod_s2_d0.2_f400"]
    thr = hold["threshold"]
    assert thr["basis"] == "hold" and thr["reference"] == "creep_s2" and mod["threshold"] == thr
    assert hold["analysis"]["threshold_d2"] == mod["analysis"]["threshold_d2"] == thr["threshold"]
    typed = vane_dem.read_study(out)
    assert typed.as_json()["rearrangements"] == s["rearrangements"]
    assert typed.rearrangements[0].threshold.set_by in ("quantile", "floor")
    # recomputed here from the hold's dump, in float64, from the modulation's start (ramp 0: a step load; t_w)
    rec = storage.read_record(out / "runs" / "creep_s2.h5")
    ana = Rearrangements.from_dump(out / "runs" / "creep_s2.dump", timestep=rec.meta["run"]["dt"], selection="type 1",
                                   diameter=2e-4, shell=Shell(r_in=4e-4, r_out=9e-4, z_lo=0.0, z_hi=1.4e-3),
                                   lag=2, keep_values=True).run()
    t0 = ana.results.times - ana.results.window
    pooled = np.concatenate([v for t, v in zip(t0, ana.results.d2min_values) if v.size and t >= 0.005 - 1e-12])
    want = tail_threshold(pooled, p=0.01, floor=ana.results.noise_floor_m2)
    assert thr["n"] == want["n"] and thr["threshold"] == pytest.approx(want["threshold"] / 4e-8, rel=1e-12)
    # by construction the hold's own windows after the load exceed it in about 1 % of the grain-windows
    ev = np.asarray([np.nan if v is None else v for v in hold["rate"]]) * hold["analysis"]["shell_volume_m3"] \
        * hold["analysis"]["window_s"]
    late = np.asarray([t is not None and t - hold["analysis"]["window_s"] >= 0.005 - 1e-12 for t in hold["times"]])
    assert np.nansum(ev[late]) == pytest.approx(0.01 * thr["n"], abs=1.5)
    assert "per sigma0 the D2min that its unmodulated hold" in (out / "report.md").read_text()
