"""The gamma_dot_inf estimator: a known slope back, an honest interval, the linear regime detected."""

import numpy as np
import pytest

from vane_dem.measure import creep
from vane_dem.errors import InputError

P = 0.01  # modulation period, s
SLOPE = 3e-3  # 1/s


def _synthetic(rng, t, slope=SLOPE, noise=3e-5):
    # a line plus the elastic oscillation (with a harmonic) plus sample noise
    return (1e-3 + slope * t + 5e-5 * np.sin(2 * np.pi * t / P + 0.3) + 2e-5 * np.sin(4 * np.pi * t / P)
            + rng.normal(0.0, noise, t.size))


def test_period_means_remove_the_oscillation_off_grid():
    t = np.arange(0.0, 0.2, 0.00047)  # the grid does not divide the period
    y = 2.0 * t + np.sin(2 * np.pi * t / P)
    c, m = creep.period_means(t, y, 0.0, P)
    assert len(c) == 19
    np.testing.assert_allclose(m, 2.0 * c, atol=2e-4)  # the sine averages out to interpolation accuracy


def test_recovers_slope_with_correct_coverage():
    t = np.arange(0.0, 0.4, 0.00047)
    hits, est = 0, []
    n = 300
    for i in range(n):
        d = creep.drift_rate(t, _synthetic(np.random.default_rng(i), t), 0.0, P, seed=i, n_boot=800)
        hits += d.ci[0] <= SLOPE <= d.ci[1]
        est.append(d.gamma_dot_inf)
        assert d.resolved
    coverage = hits / n
    # nominal 95 %: binomial sd ~1.3 % at n = 300
    assert 0.90 <= coverage <= 0.99, coverage
    assert np.mean(est) == pytest.approx(SLOPE, rel=2e-3)
    # the interval is not vacuous: its width is of the order of the real scatter
    assert np.std(est) < d.resolution < 6 * np.std(est)


def test_zero_drift_is_reported_unresolved():
    t = np.arange(0.0, 0.3, 0.0005)
    d = creep.drift_rate(t, _synthetic(np.random.default_rng(5), t, slope=0.0), 0.0, P)
    assert not d.resolved
    assert "below what the run length can resolve" in d.note
    assert d.ci[0] < 0 < d.ci[1]


def test_linear_regime_detected_after_a_transient():
    t = np.arange(0.0, 0.6, 0.0005)
    rng = np.random.default_rng(2)
    # a fast-decaying extra rate (the fluidity relaxing to f*) then steady drift
    g = _synthetic(rng, t, noise=1e-5) + 4e-4 * (1 - np.exp(-t / 0.03))
    d = creep.drift_rate(t, g, 0.0, P)
    assert d.linear and d.t_start >= 0.05
    assert d.ci[0] <= SLOPE <= d.ci[1]
    # without detection the transient biases the slope upwards, outside the interval
    nd = creep.drift_rate(t, g, 0.0, P, detect=False)
    assert nd.gamma_dot_inf > d.ci[1]


def test_too_few_periods_refused():
    t = np.arange(0.0, 0.03, 0.0005)
    with pytest.raises(InputError, match="whole modulation periods"):
        creep.drift_rate(t, t, 0.0, P)


def test_log_creep_prefers_the_log_law():
    t = np.linspace(0.001, 0.3, 400)
    g = 1e-4 * np.log(t / 1e-4)
    lc = creep.log_creep(t, g, 0.0)
    assert lc.c1 == pytest.approx(1e-4, rel=1e-6)
    assert lc.r2_log > 0.999 > lc.r2_lin
