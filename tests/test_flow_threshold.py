"""sigma_D measured without a fit: bisection on holds that arrest or flow, and the fit-free prediction it gives.

Known answers: a bisection on a known fate finds its edge to the bracket's
resolution; the letter's elastic drift is 4 s / sqrt(1 - s^2) for a triangle
and the closed form's drift in delta / G; through the runner hook (no
LAMMPS), records of the fluidity model with known G, a, r and noise give
each replica's G sqrt(a/r) back within 10 %, and the model's own drift then
agrees with the fit-free prediction.
"""

import math

import numpy as np
import pytest

import vane_dem
from vane_dem import storage, study
from vane_dem.errors import RunawayError
from vane_dem.fluidity import theory
from vane_dem.measure import flow_threshold as ft
from synthetic_runner import DEMO_PLAIN, ScatteredRunner


def test_bisection_finds_a_known_edge_to_its_resolution():
    edge = 7.3
    r = ft.bisect(lambda s: ft.FLOWS if s > edge else ft.ARRESTS, 2.0, 32.0, 6)
    assert r.lo < edge <= r.hi and r.hi / r.lo == pytest.approx(16.0 ** (1 / 2**6))  # halved in log stress
    assert r.value == pytest.approx(math.sqrt(r.lo * r.hi)) and abs(math.log(r.value / edge)) <= math.log(r.factor)
    assert [p.sigma for p in r.probes][:3] == pytest.approx([8.0, 4.0, 4.0 * math.sqrt(2)]) and r.reason is None


@pytest.mark.parametrize("fate, says", [(ft.ARRESTS, "every probe arrested"), (ft.FLOWS, "every probe flowed"),
                                        (ft.UNDECIDED, "decided nothing")])
def test_a_bisection_that_never_brackets_says_so(fate, says):
    r = ft.bisect(lambda s: fate, 5.0, 15.0, 4)
    assert math.isnan(r.value) and says in r.reason
    assert len(r.probes) == (1 if fate == ft.UNDECIDED else 4)  # an undecided probe ends the bisection
    assert r.as_dict()["ci"] == [r.lo, r.hi] and r.as_dict()["units"] == "Pa"


def test_a_probes_fate_from_its_record():
    assert ft.probe_state("complete (stopped: gamma > protocol.stop_strain = 0.5 at t = 0.1 s)") == ft.FLOWS
    # the runaway guard's record flowed (its status as the guard's error writes it); the word alone decides nothing
    runaway = storage.failure_status(RunawayError("vane runaway at t = 0.1 s: |omega| = 9 rad/s exceeds the limit"))
    assert ft.probe_state(runaway) == ft.FLOWS
    assert ft.probe_state("failed: RunError: the runaway guard was not set up") == ft.UNDECIDED
    assert ft.probe_state("failed: lost atoms") == ft.UNDECIDED and ft.probe_state(None) == ft.UNDECIDED
    t = np.linspace(0.0, 0.4, 801)  # loaded at 0.02 s, ringing over at 0.05 s
    fates = {}
    for name, g in {"log creep": 0.02 + 1e-3 * np.log1p(np.maximum(t - 0.02, 0) / 1e-3),  # rate ~ 1/t: arrest
                    "stopped": np.minimum(t, 0.03),  # a large load transient, then nothing: arrest
                    "steady": 0.02 + 0.1 * t,  # a constant rate: flow
                    "accelerating": 0.02 + t**2,  # flow
                    "at the threshold": 0.02 + 1e-3 * np.sqrt(t)}.items():  # rate ~ t^-1/2: just flowing
        fates[name] = ft.probe_state("complete", t, g, t_load=0.02, t_start=0.05)
    assert fates == {"log creep": ft.ARRESTS, "stopped": ft.ARRESTS, "steady": ft.FLOWS, "accelerating": ft.FLOWS,
                     "at the threshold": ft.FLOWS}
    assert ft.rate_slope(t, 0.02 + 1e-3 * np.log1p(np.maximum(t - 0.02, 0) / 1e-3), 0.02, 0.05) == pytest.approx(
        -1.0, abs=0.05)
    assert ft.probe_state("complete", t[:10], t[:10], t_load=0.02, t_start=0.05) == ft.UNDECIDED  # too short


@pytest.mark.parametrize("s", [0.1, 0.45, 0.9])
def test_the_letters_elastic_drift(s):
    sigma_D, delta, freq, G = 10.0, 0.3, 40.0, 2e4
    tri = theory.elastic_drift(s * sigma_D, sigma_D, theory.sigma_dot_triangle(delta, freq), delta, freq)
    assert tri == pytest.approx(4 * s / math.sqrt(1 - s * s), rel=1e-12)
    sine = theory.sigma_dot_sine(delta, freq)
    pred = theory.predict(G, sigma_D, s * sigma_D, sine)  # the closed form's strain per cycle, in delta / G
    assert theory.elastic_drift(s * sigma_D, sigma_D, sine, delta, freq) == pytest.approx(
        pred.gamma_dot_inf / freq / (delta / G), rel=1e-12)
    assert theory.elastic_drift(sigma_D, sigma_D, sine, delta, freq) is None  # at the threshold: flow


# the letter-style synthetic study of test_study_replicas, with five probes per replica and DEM-like noise
LEVELS = [0.25, 0.4]
OVERRIDES = {**DEMO_PLAIN, "study.sigma0_fraction": LEVELS, "study.points": [[0.01, 100.0], [0.04, 100.0], [0.04, 250.0]],
             "study.delta_fraction": True, "study.replicas": 3, "study.threshold_sigma_max": 40.0, "study.t_w": 0.2,
             "study.sigma_D_probes": 5}
RUNNER = ScatteredRunner(noise=2e-5)


@pytest.fixture(scope="module")
def probed(tmp_path_factory):
    sc, spec = study.load_study("demo", OVERRIDES)
    out = tmp_path_factory.mktemp("probed") / "study"
    return spec, out, study.run_study(sc, spec, out, runner=RUNNER, workers=2, progress=False, figure_formats=("png",))


def test_each_replica_measures_its_own_sigma_D_within_ten_percent(probed):
    spec, out, s = probed
    measured = []
    for e in s.replica_list:
        true = RUNNER.for_seed(e.seed)
        rep = s.replica(e.index)
        m = rep.sigma_D_measured
        assert m.ci[0] < true.sigma_D <= m.ci[1], (m, true.sigma_D)
        assert abs(m.value / true.sigma_D - 1) < 0.1 and e.sigma_D_measured == m.value
        # the hold at the upper level (0.4 sigma_Y, inside the bracket) arrested: the probes bisect from there
        assert [p.state for p in m.probes][0] == "arrests" and len(m.probes) == 1 + spec.sigma_D_probes
        assert m.ci[1] / m.ci[0] == pytest.approx((spec.sigma_D_bracket[1] / LEVELS[1]) ** (1 / 2**spec.sigma_D_probes))
        measured.append(m.value)
        assert all((rep.path / "runs" / f"probe_s{p.sigma:g}.h5").is_file() for p in m.probes[1:])
    assert s.sigma_D_measured.value == pytest.approx(sorted(measured)[1]) and s.sigma_D_measured.units == "Pa"
    assert "σ_D measured (no fit)" in (out / "replicas" / "r00" / "report.md").read_text()
    # the top report leads with it, as summary.json has it (three replicas: with its interval)
    iv = s.sigma_D_measured
    assert (f"- sigma_D measured (holds, no fit; the threshold of the verdict) = {iv.value:.3g} Pa "
            f"[{iv.ci[0]:.3g}, {iv.ci[1]:.3g}]") in (out / "report.md").read_text()


def test_the_fit_free_prediction_is_the_models_own(probed):
    """The synthetic drift is the model's; predicted with its own sigma_D (measured) and G (lock-in), no fit."""
    _, out, s = probed
    v = s.verdict
    assert v["eta_ratio"].status == "agrees", v["eta_ratio"]
    assert v["eta_ratio_fit"].status in ("agrees", "unresolved") and "of the fit" in v["eta_ratio_fit"].why
    assert v["sigma0_dependence"].status == "agrees", v["sigma0_dependence"]
    drifting = [p for p in s.points if p.states.drifting == p.n_replicas]
    assert len(drifting) >= 5  # the noise leaves the smallest drift undecided at the lower level
    for p in drifting:
        assert p.elastic_drift_ci[0] <= p.elastic_drift <= p.elastic_drift_ci[1]
        # the triangle's letter value is 4 s / sqrt(1 - s^2): between the levels' s, the same for every replica
        assert 0.5 < p.elastic_drift / p.elastic_drift_letter < 2.0, p
        assert p.ratio_measured == pytest.approx(1.0, abs=0.5)
    r0 = s.replica(0)
    for q in r0.points:
        assert q.units["elastic_drift"] == "1" and q.eta_pred_measured > 0 and q.s_factor > 0
    assert (out / "fig_elastic_drift.png").stat().st_size > 0
    assert "](fig_elastic_drift.png)" in (out / "report.md").read_text()


@pytest.mark.slow  # kept out of the default run for its length: -m slow
def test_a_rerun_reuses_every_probe(probed, capsys):
    spec, out, s = probed
    sc, _ = study.load_study("demo", OVERRIDES)
    again = study.run_study(sc, spec, out, runner=RUNNER, workers=1, progress=False, figure_formats=())
    probes = {k: v for k, v in again.runs.items() if "/probe_" in k}
    assert len(probes) == 3 * spec.sigma_D_probes and all(v.reused for v in probes.values())
    assert again.sigma_D_measured == s.sigma_D_measured


def test_without_probes_the_verdict_says_why_eta_ratio_is_unresolved(tmp_path):
    sc, spec = study.load_study("demo", {**OVERRIDES, "study.sigma_D_probes": 0, "study.replicas": 1,
                                         "study.sigma0_fraction": [0.25]})
    s = study.run_study(sc, spec, tmp_path, runner=RUNNER, workers=1, progress=False, figure_formats=())
    assert s.verdict["eta_ratio"].status == "unresolved" and s.replica(0).sigma_D_measured is None
    assert vane_dem.read_study(tmp_path).sigma_D_measured.n_replicas == 0
