"""The verdict on synthetic replica populations with known answers (no LAMMPS)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from vane_dem.fluidity import theory
from vane_dem.measure import replicas as rp
from vane_dem.study.products import over_replicas as rp_products
from vane_dem.study.judging import verdict as vd
from vane_dem.study.over_replicas.reducers import point_stats

G, SIGMA_D = 2.0e4, 10.0
LEVELS = (0.4, 0.6)          # sigma0 / sigma_Y
DELTAS = (0.02, 0.04, 0.08, 0.16)  # delta / sigma0, at FREQS[0]
FREQS = (50.0, 100.0, 200.0)       # at DELTAS[1]


def _state(kind, g=1.0):
    iv = rp.Interval(g, 0.95 * g, 1.05 * g, n=1)
    return rp.RunState(kind, iv, kind)


def _points():
    return [(lv, dk, FREQS[0]) for lv in LEVELS for dk in DELTAS] + \
           [(lv, DELTAS[1], f) for lv in LEVELS for f in FREQS[1:]]


def _population(rate, n_rep=6, seed=0, noise=0.05):
    """Replica runs whose excess drift is ``rate(replica strength, sigma0, delta, freq)`` (0: arrested)."""
    rng = np.random.default_rng(seed)
    runs = []
    for rep in range(n_rep):
        sigma_y = 6.0 * math.exp(rng.normal(0, 0.2))    # each packing its own strength
        strength = math.exp(rng.normal(0, 0.5))          # and its own modulus G strength
        for lv, dk, f in _points():
            s0 = lv * sigma_y
            d = dk * s0
            g = rate(strength, s0, d, f) * math.exp(rng.normal(0, noise))
            omega = 2 * math.pi * f
            pred = strength * G * math.sqrt(2 * (1 - (s0 / SIGMA_D) ** 2)) * SIGMA_D / (omega * d) if s0 < SIGMA_D else None
            # measured without a fit on the same packing: its modulus and sigma_D; the drift in delta / G
            sf = s0 / SIGMA_D / math.sqrt(1 - (s0 / SIGMA_D) ** 2) if s0 < SIGMA_D else None
            letter = theory.elastic_drift(s0, SIGMA_D, 2 * math.pi * f * d / math.sqrt(2), d, f)
            runs.append(vd.ReplicaRun(rep, lv, s0, dk, d, f, _state("drifting" if g > 0 else "arrested", g),
                                      g, 2 * omega * d / math.pi, pred, SIGMA_D, eta_pred_measured=pred,
                                      elastic_drift=g / f / (d / (strength * G)), elastic_drift_letter=letter,
                                      s_factor=sf))
    return runs


def _letter(strength, s0, d, f):
    # the secular drift: gamma_dot = sigma0 f*/G with f* = (omega delta/sqrt 2)/(sigma_D sqrt(1 - s^2)) (sine)
    sdot = 2 * math.pi * f * d / math.sqrt(2)
    return s0 * sdot / (strength * G * SIGMA_D * math.sqrt(1 - (s0 / SIGMA_D) ** 2))


def test_the_letters_drift_agrees_with_every_claim():
    runs = _population(_letter)
    out = {c.name: c for c in vd.claims(runs)}
    assert list(out) == list(vd.CLAIMS)
    for name, c in out.items():
        assert c.status == "agrees", (name, c)
        assert c.n_runs > 0
    assert out["eta_ratio"].ci[0] <= 1.0 <= out["eta_ratio"].ci[1]
    assert out["delta_exponent"].estimate == pytest.approx(1.0, abs=0.1)
    stats = point_stats(runs)
    assert len(stats) == len(_points()) and all(s.fraction_drifting.estimate == 1.0 for s in stats)
    assert all(s.strain_per_cycle.finite and s.n_replicas == 6 for s in stats)


def test_one_sigma0_level_leaves_the_collapse_unresolved_and_says_why():
    runs = [r for r in _population(_letter) if r.level == LEVELS[0]]
    out = {c.name: c for c in vd.claims(runs)}
    c = out["eta_star_collapse"]
    assert c.status == "unresolved" and c.n_runs == 0 and "two sigma0 levels" in c.why
    assert out["delta_exponent"].status == "agrees"  # the claims within one level are still judged


def test_a_threshold_ratchet_disagrees_on_delta_and_threshold():
    def ratchet(strength, s0, d, f):
        dc = 0.05 * s0
        return 1e-3 * strength * f * ((d - dc) / s0) ** 2 if d > dc else 0.0

    out = {c.name: c for c in vd.claims(_population(ratchet))}
    assert out["delta_exponent"].status == "disagrees" and out["delta_exponent"].estimate > 1.5
    assert out["no_threshold"].status == "disagrees" and out["no_threshold"].estimate == 0.0


def test_half_the_replicas_arrested():
    half = _population(lambda strength, s0, d, f: _letter(strength, s0, d, f), n_rep=12, seed=3)
    runs = [r if r.replica % 2 == 0 else vd.ReplicaRun(r.replica, r.level, r.sigma0, r.delta_key, r.delta, r.freq,
                                                       _state("arrested"), 0.0, r.R_sigma, r.eta_pred, r.sigma_D)
            for r in half]
    for s in point_stats(runs):
        assert s.fraction_drifting.estimate == pytest.approx(0.5)
        assert s.fraction_drifting.contains(0.5) and s.fraction_drifting.n == 12
        assert s.states == {"arrested": 6, "drifting": 6, "flowing": 0, "undecided": 0}
    # the drift statistics come from the drifting ones only: still the letter's exponent
    assert {c.name: c for c in vd.claims(runs)}["delta_exponent"].status == "agrees"


def test_the_replicas_a_target_needs_count_the_arrested_ones_too():
    half = _population(_letter, n_rep=12, seed=3, noise=0.4)
    runs = [r if r.replica % 2 == 0 else vd.ReplicaRun(r.replica, r.level, r.sigma0, r.delta_key, r.delta, r.freq,
                                                       _state("arrested"), 0.0, r.R_sigma, r.eta_pred, r.sigma_D)
            for r in half]
    stats = point_stats(runs, target=0.3)
    for s in stats:  # each point's need is its six drifting replicas' own scatter's
        here = (s.level, s.delta_key, s.freq)
        spc = [r.strain_per_cycle for r in runs if r.drifting and (r.level, r.delta_key, r.freq) == here]
        assert len(spc) == 6 and s.drifting_replicas_needed == rp.replicas_for_width(spc, 0.3)
    def point(name, needed, states, n):  # the fields of a StudyPoint the plan reads
        return SimpleNamespace(name=name, drifting_replicas_needed=needed, states=SimpleNamespace(**states), n_replicas=n)

    points = [point(f"p{i}", s.drifting_replicas_needed, s.states, s.n_replicas) for i, s in enumerate(stats)]
    need = rp_products.replicas_for_target(points, 0.3)
    worst = max(s.drifting_replicas_needed for s in stats)
    assert need.replicas == 2 * worst and need.per_point[need.point] == 2 * worst  # half arrest
    # undecided replicas add nothing either: 6 drifting of 12 with the other six undecided needs as much
    undecided = point("p0", points[0].drifting_replicas_needed, {"drifting": 6, "arrested": 0, "flowing": 0,
                                                                  "undecided": 6}, 12)
    assert rp_products.replicas_for_target([undecided], 0.3).replicas == 2 * points[0].drifting_replicas_needed
    none = point("p", None, {"drifting": 0}, 4)
    assert rp_products.replicas_for_target([none], 0.3).replicas is None


def test_too_few_replicas_are_unresolved_not_agreeing():
    out = {c.name: c for c in vd.claims(_population(_letter, n_rep=2))}
    assert all(c.status == "unresolved" for c in out.values() if c.name != "no_threshold")


def test_replica_figure_draws_each_replica_and_the_median():
    """The figure's median dots are the medians over replicas; arrested runs are not drawn; axes carry units."""
    from dataclasses import replace

    from vane_dem.study.over_replicas.aggregate import Aggregate
    from vane_dem.study.products.replica_figures import replica_figure

    runs = _population(_letter, n_rep=4)
    runs[0] = replace(runs[0], state=_state("arrested", 0.0), gamma_dot_inf=0.0)
    nan = rp.Interval(math.nan, math.nan, math.nan)
    agg = Aggregate(None, (), tuple(runs), tuple(point_stats(runs)), (), *([nan] * 14))
    fig = replica_figure(agg)
    ax = fig.axes[0]
    lv, f = LEVELS[0], FREQS[0]
    label = f"σ0 = {lv:g} σ_Y, f = {f:g} Hz: median"
    med = next(ln for ln in ax.lines if ln.get_label() == label)
    for x, y in zip(med.get_xdata(), med.get_ydata()):
        at = [r.strain_per_cycle for r in runs if r.drifting and r.level == lv and r.freq == f and r.delta_key == x]
        assert y == pytest.approx(np.median(at))
    thin = [ln for ln in ax.lines if ln.get_label().startswith("_")]
    assert len(thin) == 4 * len(LEVELS)  # one line per replica and level
    assert len(med.get_xdata()) == len(DELTAS)
    # the omega panel: one median line per level at the one amplitude run at several frequencies, none for the rest
    labels = [ln.get_label() for ln in fig.axes[1].lines if not ln.get_label().startswith("_")]
    assert sorted(labels) == sorted([f"σ0 = {lv:g} σ_Y, δ/σ0 = {DELTAS[1]:g}: median" for lv in LEVELS]
                                    + ["slope 1 (the letter)", "one replica"])
    for a in fig.axes:  # named in words; a unit in brackets where there is one, never "[dimensionless]"
        for label in (a.get_xlabel(), a.get_ylabel()):
            assert any(len(w) >= 4 and w.isalpha() for w in label.split()) and "dimensionless" not in label, label
