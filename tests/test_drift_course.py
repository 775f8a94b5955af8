"""The drift's time course (windows of periods) and the avalanche count, on records with a known drift."""

from __future__ import annotations

import numpy as np
import pytest

from vane_dem.measure import drift_course as dc
from vane_dem.study.judging.verdict import ReplicaRun, claims, settle_ratio
from vane_dem.measure import replicas as rp

F = 40.0  # Hz
P = 1.0 / F


def record(n_periods: int, per_period, *, samples: int = 32, ripple: float = 1e-4, t0: float = 0.1):
    """A record whose period-mean strain rises by ``per_period(k)`` over period k, with a triangle-phase ripple."""
    t = t0 + P * np.arange(n_periods * samples + 1) / samples
    k = (t - t0) / P
    steps = np.array([per_period(j) for j in range(n_periods + 1)])
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    whole = np.floor(k).astype(int)
    g = cum[whole] + (k - whole) * steps[whole] + ripple * np.sin(2 * np.pi * k)
    return t, g


def test_a_steady_drift_is_the_same_in_every_window():
    t, g = record(88, lambda k: 2e-5)
    wins = dc.drift_windows(t, g, 0.1, P)
    assert [(w.start, w.end) for w in wins] == [(2, 5), (5, 10), (10, 20), (20, 40), (40, 80), (80, 88)]
    assert all(w.strain_per_period == pytest.approx(2e-5, rel=1e-6) for w in wins)


def test_a_drift_that_builds_up_grows_window_by_window():
    # strain per period growing linearly, k x 1e-6: the period means grow as k^2 / 2 x 1e-6, and a window's
    # least-squares slope over its periods a .. b-1 is 1e-6 times their mean, (a + b - 1) / 2
    t, g = record(40, lambda k: 1e-6 * k)
    wins = dc.drift_windows(t, g, 0.1, P)
    for w in wins:
        assert w.strain_per_period == pytest.approx(1e-6 * 0.5 * (w.start + w.end - 1), rel=1e-3), w
    assert wins[-1].strain_per_period > 5 * wins[0].strain_per_period


def test_runs_share_whole_windows_and_a_short_rest_is_left_out():
    assert dc.window_edges(41) == [2, 5, 10, 20, 40]  # [40, 41) is one period: left out
    assert dc.window_edges(43) == [2, 5, 10, 20, 40, 43]
    assert dc.window_edges(7) == [2, 5] and dc.window_edges(8) == [2, 5, 8] and dc.window_edges(10) == [2, 5, 10]
    assert dc.window_edges(4) == []
    t, g = record(4, lambda k: 1e-5)
    assert dc.drift_windows(t, g, 0.1, P) == ()


def test_avalanches_are_the_periods_that_slip():
    slips = {7, 19, 33}
    t, g = record(40, lambda k: 1e-3 if k in slips else 1e-5, ripple=0.0)
    av = dc.avalanches(t, g, 0.1, P)
    # each slip shows in the period means' increments of its own and of the next period
    assert av.periods == 39 and 3 <= av.count <= 6
    assert av.per_100 == pytest.approx(100 * av.count / 39)
    t, g = record(40, lambda k: 1e-5, ripple=0.0)
    assert dc.avalanches(t, g, 0.1, P).count == 0
    t, g = record(40, lambda k: 1e-3 if k in slips else 1e-5, ripple=0.0)
    assert dc.time_course(t, g, 0.1, P) == (dc.drift_windows(t, g, 0.1, P), av)  # the two, means taken once


def _run(replica, windows, full=True):
    state = rp.RunState("drifting", rp.Interval(1e-3, 5e-4, 2e-3), "test")
    return ReplicaRun(replica, 0.3, 10.0, 0.12, 1.2, F, state, 1e-3, 1.0, windows=windows, full_length=full)


def test_drift_settled_is_the_last_windows_drift_over_periods_5_to_10():
    steady = ((2, 5, 0.1), (5, 10, 0.1), (10, 20, 0.1), (80, 88, 0.1))
    growing = ((2, 5, 0.05), (5, 10, 0.1), (10, 20, 0.2), (80, 88, 0.8))
    assert settle_ratio(_run(0, steady)) == pytest.approx(1.0)
    assert settle_ratio(_run(0, growing)) == pytest.approx(8.0)
    assert settle_ratio(_run(0, ((2, 5, 0.1), (5, 10, 0.1)))) is None  # its last window is periods 5-10
    by = {c.name: c for c in claims([_run(k, steady) for k in range(6)])}
    assert by["drift_settled"].status == "agrees" and by["drift_settled"].estimate == pytest.approx(1.0)
    by = {c.name: c for c in claims([_run(k, growing) for k in range(6)])}
    assert by["drift_settled"].status == "disagrees"
    # without a full-length run the claim is not made
    assert "drift_settled" not in {c.name for c in claims([_run(k, steady, full=False) for k in range(6)])}
