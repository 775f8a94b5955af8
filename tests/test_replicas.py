"""Statistics over replicas: known answers for intervals, paired exponents, run states, verdicts and the lock-in."""

import math

import numpy as np
import pytest
from scipy import stats

from vane_dem.measure import replicas as rp


def test_wilson_interval_matches_its_formula_and_covers():
    iv = rp.fraction_ci(3, 10)
    z = 1.959963984540054
    p, n = 0.3, 10
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert (iv.lo, iv.hi) == pytest.approx((centre - half, centre + half), rel=1e-9)
    assert rp.fraction_ci(0, 4).lo == 0.0 and rp.fraction_ci(4, 4).hi == pytest.approx(1.0)
    assert not rp.fraction_ci(0, 0).finite
    rng = np.random.default_rng(1)
    hits = sum(rp.fraction_ci(int(k), 8).contains(0.5) for k in rng.binomial(8, 0.5, 2000))
    assert 0.9 <= hits / 2000 <= 1.0


def test_replica_median_and_geometric_mean_intervals_cover_the_truth():
    rng = np.random.default_rng(2)
    trials = 2000
    for n in (4, 6, 10):
        cov_med = cov_gm = cov_mean = 0
        for _ in range(trials):
            x = rng.lognormal(mean=0.0, sigma=1.0, size=n)  # true median = true geometric mean = 1
            med = rp.replica_median(x)
            cov_med += med.contains(1.0)
            cov_gm += rp.geometric_mean(x).contains(1.0)
            cov_mean += rp.replica_mean(np.log(x)).contains(0.0)
        # the median's interval states its own coverage (below 95 % under six replicas), and keeps it
        assert cov_med / trials >= med.level - 0.02, (n, cov_med / trials, med.level)
        assert abs(cov_gm / trials - 0.95) < 0.02 and abs(cov_mean / trials - 0.95) < 0.02, n
    assert rp.replica_median(np.arange(4.0)).level == pytest.approx(0.875)
    assert rp.geometric_mean([2.0, 8.0, 4.0]).estimate == pytest.approx(4.0)
    same = rp.replica_median([3.0, 3.0, 3.0])
    assert (same.estimate, same.lo, same.hi) == (3.0, 3.0, 3.0)


def test_replicas_for_width_is_the_smallest_count_whose_interval_reaches_the_target():
    rng = np.random.default_rng(5)
    x = rng.lognormal(0.0, 0.6, size=8)
    s, h = np.std(np.log(x), ddof=1), math.asinh(0.3)
    n = rp.replicas_for_width(x, 0.3)

    def half(k):  # the geometric mean's log half-width at k replicas and this scatter
        return 2.0 if k < 2 else float(stats.t.ppf(0.975, k - 1) * s / math.sqrt(k))

    assert half(n) <= h < half(n - 1)
    assert n > len(x)  # +-30 % is beyond 8 replicas at a log-scatter of 0.6
    # drawn anew at that count from the same law, the interval's relative half-width is about the target
    widths = []
    for _ in range(400):
        iv = rp.geometric_mean(rng.lognormal(0.0, s, size=n))
        widths.append((iv.hi - iv.lo) / (2 * iv.estimate))
    assert 0.25 < np.median(widths) < 0.33
    # what the present sample already meets needs no more; no scatter, nothing to plan from
    assert rp.replicas_for_width(x, 10.0) == 3
    assert rp.replicas_for_width([1.0, 1.0, 1.0], 0.3) == 3
    assert rp.replicas_for_width([1.0, 2.0], 0.3) is None and rp.replicas_for_width([1.0, -1.0, 2.0], 0.3) is None
    assert rp.replicas_for_width(x, 1e-6, most=1000) is None


def test_too_few_replicas_give_no_interval():
    assert not rp.replica_median([1.0, 2.0]).finite and rp.replica_median([1.0, 2.0]).estimate == 1.5
    assert not rp.geometric_mean([1.0, -1.0, 2.0]).finite


def test_paired_exponent_cancels_the_packing_strength():
    rng = np.random.default_rng(3)
    deltas = np.array([0.25, 0.5, 1.0, 2.0])
    groups = {}
    for r in range(6):
        strength = 10 ** rng.uniform(-1, 1)  # packings differ 100x in their drift
        groups[r] = (deltas, strength * deltas**1.0 * np.exp(rng.normal(0, 0.05, deltas.size)))
    iv = rp.paired_exponent(groups)
    assert iv.contains(1.0) and iv.hi - iv.lo < 0.2 and iv.n == 6
    # pooling the points instead mixes packings: the slope is lost in their scatter
    x = np.concatenate([g[0] for g in groups.values()])
    y = np.concatenate([g[1] for g in groups.values()])
    resid = np.log(y) - np.polyval(np.polyfit(np.log(x), np.log(y), 1), np.log(x))
    assert np.std(resid) > 5 * 0.05
    ratchet = {r: (deltas, (deltas - 0.2) ** 2) for r in range(4)}
    assert rp.paired_exponent(ratchet).estimate > 1.5


def test_judge_statuses():
    ok = rp.judge("delta_exponent", rp.Interval(1.02, 0.9, 1.1, n=5), 1.0, tolerance=0.3, n_runs=20)
    assert ok.status == "agrees" and ok.ci == (0.9, 1.1) and ok.expected == 1.0
    bad = rp.judge("delta_exponent", rp.Interval(2.0, 1.7, 2.3, n=5), 1.0, tolerance=0.3, n_runs=20)
    assert bad.status == "disagrees" and "lies beyond" in bad.why
    # a real but small deviation, measured precisely, is within the letter's leading order
    small = rp.judge("omega_exponent", rp.Interval(1.005, 1.001, 1.009, n=3), 1.0, tolerance=0.3, n_runs=9)
    assert small.status == "agrees"
    edge = rp.judge("delta_exponent", rp.Interval(1.4, 1.2, 1.6, n=5), 1.0, tolerance=0.3, n_runs=20)
    assert edge.status == "unresolved"
    wide = rp.judge("delta_exponent", rp.Interval(1.1, 0.2, 2.0, n=3), 1.0, tolerance=0.3, n_runs=9)
    assert wide.status == "unresolved"
    assert rp.judge("x", rp.Interval(1.0, math.nan, math.nan), 1.0, tolerance=0.3, n_runs=2).status == "unresolved"
    ratio = rp.judge("eta_ratio", rp.Interval(1.2, 0.8, 1.6), 1.0, tolerance=math.log(2), n_runs=8, log=True)
    assert ratio.status == "agrees"
    assert rp.judge_no_threshold(rp.fraction_ci(8, 8), 0.1).status == "agrees"
    assert rp.judge_no_threshold(rp.fraction_ci(0, 8), 0.1).status == "disagrees"
    assert rp.judge_no_threshold(rp.fraction_ci(2, 4), 0.1).status == "unresolved"


def test_lock_in_recovers_the_moduli_through_a_drift():
    f, G1, G2 = 50.0, 2.0e4, 3.0e3
    w = 2 * math.pi * f
    t = np.linspace(0.0, 0.4, 801)  # 40 samples per period, the last one at 0.4 s
    delta = 1.5
    sigma = 10.0 + delta * np.sin(w * t)
    # strain of a linear viscoelastic response G* = G1 + i G2, on top of a steady creep
    Gstar = complex(G1, G2)
    amp = delta / abs(Gstar)
    gamma = 1e-3 + 2e-4 * t + amp * np.sin(w * t - np.angle(Gstar))
    li = rp.lock_in(t, sigma, gamma, f, t_from=0.1)
    assert li.G_storage == pytest.approx(G1, rel=1e-6) and li.G_loss == pytest.approx(G2, rel=1e-6)
    assert li.n_periods == 15 and len(li.G_storage_periods) == 15
    assert np.allclose(li.G_storage_periods, G1, rtol=1e-6)
    assert math.isnan(rp.lock_in(t, sigma, gamma, f, t_from=0.395).G_storage)


def test_power_law_is_exact_without_scatter_and_extrapolates():
    # each setting's replicas scatter in prefactor only by a factor that averages out in ln: exact slope
    k = [1e3, 1e4, 5e4]
    spread = np.array([0.5, 1.0, 2.0, 1.0])
    law = rp.power_law({x: 3e-6 * (x / 1e4) ** -1.8 * spread for x in k}, at=2e5)
    assert law.exponent.estimate == pytest.approx(-1.8, rel=1e-12)
    assert law.at.estimate == pytest.approx(3e-6 * 20**-1.8, rel=1e-12)
    assert law.prefactor == pytest.approx(3e-6 * 1e4**1.8, rel=1e-9)  # the line the figure draws
    assert law.exponent.lo < -1.8 < law.exponent.hi  # the replicas' scatter still gives a width
    assert law.means[1e3]["n"] == 4


def test_power_law_intervals_cover_the_truth_at_few_replicas():
    rng = np.random.default_rng(11)
    k, b, trials, hit_b, hit_at = [2e3, 1e4, 5e4], 1.3, 400, 0, 0
    for _ in range(trials):
        groups = {x: 1e-6 * (x / 1e4) ** b * np.exp(rng.normal(0, 0.8, size=4)) for x in k}
        law = rp.power_law(groups, at=2e5)
        hit_b += law.exponent.contains(b)
        hit_at += law.at.contains(1e-6 * 20**b)
    assert 0.92 <= hit_b / trials <= 0.99
    assert 0.92 <= hit_at / trials <= 0.99


def test_power_law_needs_two_settings_with_replicas():
    law = rp.power_law({1e3: [1.0, 2.0, 3.0], 1e4: [1.0, 2.0]}, at=1e5)
    assert not law.exponent.finite and not law.at.finite
    assert "1 setting" in law.exponent.method
