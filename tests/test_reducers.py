"""The reduction over replicas, declared per field (vane_dem.study.over_replicas.reducers): known answers."""

import dataclasses
import math

import numpy as np
import pytest

from vane_dem.measure import replicas as rp
from vane_dem.study.judging.verdict import ReplicaRun
from vane_dem.study.over_replicas import reducers
from vane_dem.study.over_replicas.reducers import POINT_FIELDS, REPLICA_FIELDS, PointStats, point_stats


def _run(rep, state, gdot, eta_pred=None, periods=8.0, windows=(), avalanches=None):
    iv = rp.Interval(gdot, 0.9 * gdot, 1.1 * gdot, n=1)
    return ReplicaRun(rep, 0.5, 4.0 + rep, 0.1, 0.4, 40.0, rp.RunState(state, iv, state), gdot, 1.0, eta_pred, 10.0,
                      periods, eta_pred_measured=eta_pred, elastic_drift=gdot, windows=windows, avalanches=avalanches)


def test_every_field_of_a_point_is_declared_once_and_every_declared_field_is_kept():
    named = {"level", "delta_key", "freq", "n_replicas", "states", "n_drifting", "reason"}
    fields = {f.name for f in dataclasses.fields(PointStats)}
    assert fields - named == set(POINT_FIELDS)
    assert {"sigma_Y", "G", "sigma_D_arrest"} <= set(REPLICA_FIELDS)


def test_a_point_reduces_its_drifting_runs_and_counts_every_run():
    gd = [1.0, 2.0, 4.0, 8.0, 16.0]
    runs = [_run(k, "drifting", g, eta_pred=2.0, windows=((0, 5, g),), avalanches=(k, 10)) for k, g in enumerate(gd)]
    runs += [_run(5, "arrested", 0.0, periods=math.nan), _run(6, "undecided", 3.0, periods=32.0)]
    (s,) = point_stats(runs, target=0.3)
    assert s.n_replicas == 7 and s.n_drifting == 5 and s.reason is None
    assert s.states == {"drifting": 5, "arrested": 1, "flowing": 0, "undecided": 1}
    # the fraction drifting among the decided: 5 of 6, Wilson's interval
    assert s.fraction_drifting.estimate == pytest.approx(5 / 6) and s.fraction_drifting.n == 6
    assert s.fraction_drifting.lo == pytest.approx(rp.fraction_ci(5, 6).lo)
    # the drift's statistics over the drifting runs only (strain per cycle = gamma_dot / f)
    assert s.gamma_dot_inf == 4.0
    assert s.strain_per_cycle.estimate == pytest.approx(4.0 / 40.0)
    assert s.strain_per_cycle_gmean.estimate == pytest.approx(math.exp(np.mean(np.log(gd))) / 40.0)
    assert s.drifting_replicas_needed == rp.replicas_for_width([g / 40.0 for g in gd], 0.3)
    assert s.ratio == pytest.approx(np.median([r.eta / 2.0 for r in runs[:5]]))
    # every run counts where the field says so: sigma0 4..10 Pa, periods of the runs that have them
    assert s.sigma0 == 7.0 and s.periods == 8.0 and s.periods_range == [8.0, 32.0]
    assert [(a, b, n) for a, b, n, _ in s.drift_windows] == [(0, 5, 5)] and s.drift_windows[0][3].estimate == 4.0
    assert s.avalanches == (sum(range(5)), 50)


def test_a_point_without_a_drifting_run_says_why_and_has_no_drift():
    (s,) = point_stats([_run(0, "arrested", 0.0), _run(1, "drifting", -1.0), _run(2, "undecided", 1.0)])
    # a "drifting" state with a non-positive drift is not in the drift's pool
    assert s.n_drifting == 0 and "no replica drifts" in s.reason
    assert s.gamma_dot_inf is None and s.ratio is None and math.isnan(s.eta_dem.estimate)
    assert s.drift_windows == [] and s.avalanches is None


def test_the_reducers_are_the_replica_statistics():
    x = [3.0, 1.0, 2.0, 5.0, 4.0]
    assert reducers.MEDIAN.reduce(x, 0.0) == rp.replica_median(x)
    assert reducers.GMEAN.reduce(x, 0.0) == rp.geometric_mean(x)
    assert reducers.CENTRE.reduce([*x, math.nan], 0.0) == 3.0 and reducers.CENTRE.reduce([], 0.0) is None
    assert reducers.RANGE.reduce([*x, math.inf], 0.0) == [1.0, 5.0]
