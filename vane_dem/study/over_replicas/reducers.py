"""The reduction over replicas, declared once per field: which runs, which value of each, which reducer.

A packing is one sample, so every number of a study's top level is a
reduction of one value per replica (or per run of a point, one run per
replica).  Each such field is declared here, in the manner of MDAnalysis's
``ResultsGroup`` (a reducer per field), and nowhere else:

* :data:`POINT_FIELDS`: a point's fields over its runs (``points[*]`` of the
  top summary), as :class:`PointStats`;
* :data:`REPLICA_FIELDS`: the study's fields over its replicas (``sigma_Y``,
  ``G``, ``sigma_D_arrest``, ...), the intervals of
  :class:`~vane_dem.study.over_replicas.aggregate.Aggregate`.

The reducers (:class:`Reducer`) are the few the study's statistics use
(:mod:`vane_dem.measure.replicas`): the median with its order-statistic
interval, the geometric mean with the t interval of the logs, the median
alone, the range, the fraction with its Wilson interval, the replicas a
target width needs, the per-window medians of the drift's time course and
the avalanches' totals.  Which runs a field takes is part of its
declaration: every run of the point, or its drifting runs only (arrested
and drifting runs are different populations).  Pure functions; SI units.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict, dataclass
from typing import Any, Callable, Iterable, Literal

import numpy as np

from ...fluidity.theory import observation_periods
from ...measure import replicas as rp
from ..judging.verdict import ReplicaRun

#: the runs a point's field is taken over
Over = Literal["runs", "drifting"]


@dataclass(frozen=True)
class Reducer:
    """One way of reducing the values of the replicas: ``reduce(values, target)``; ``method`` says how, in words."""

    name: str
    method: str
    reduce: Callable[[list, float], Any]


def _centre(values: list, target: float) -> float | None:
    x = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(x)) if x else None


def _range(values: list, target: float) -> list[float | None]:
    x = [v for v in values if math.isfinite(v)]
    return [min(x), max(x)] if x else [None, None]


def _fraction(states: list, target: float) -> rp.Interval:
    k = sum(s == "drifting" for s in states)
    return rp.fraction_ci(k, k + sum(s == "arrested" for s in states))


def _windows(per_run: list, target: float) -> list[tuple[int, int, int, rp.Interval]]:
    by: dict[tuple[int, int], list[float]] = {}
    for windows in per_run:
        for a, b, x in windows:
            by.setdefault((a, b), []).append(x)
    return [(a, b, len(xs), rp.replica_median(xs)) for (a, b), xs in sorted(by.items())]


def _totals(per_run: list, target: float) -> tuple[int, int] | None:
    return (sum(c for c, _ in per_run), sum(p for _, p in per_run)) if per_run else None


MEDIAN = Reducer("median", "median over replicas, distribution-free order-statistic interval",
                 lambda x, target: rp.replica_median(x))
GMEAN = Reducer("geometric mean", "geometric mean over replicas, t interval of the logs",
                lambda x, target: rp.geometric_mean(x))
CENTRE = Reducer("median value", "median over replicas of the finite values (no interval); None without one", _centre)
RANGE = Reducer("range", "[smallest, largest] finite value over replicas", _range)
FRACTION = Reducer("fraction drifting", "drifting among decided (drifting or arrested) runs, Wilson score interval",
                   _fraction)
NEEDED = Reducer("replicas needed", "drifting replicas the geometric mean's interval needs for +-target at the scatter "
                 "seen (None below three)", lambda x, target: rp.replicas_for_width(x, target))
WINDOWS = Reducer("per-window median", "per window of periods: (start, end, replicas, median over them with its "
                  "order-statistic interval)", _windows)
TOTALS = Reducer("totals", "(count, periods) summed over the runs that counted them; None where none did", _totals)


@dataclass(frozen=True)
class PointField:
    """A point's field over its runs: each run's value (None leaves the run out), the runs it is taken over, the reducer."""

    of: Callable[[ReplicaRun], Any]
    over: Over
    by: Reducer


def _ratio(num: float, den: float | None) -> float | None:
    return num / den if den else None


#: every field of a point over replicas, its runs and its reducer (the keys of :class:`PointStats`)
POINT_FIELDS: dict[str, PointField] = {
    "sigma0": PointField(lambda r: r.sigma0, "runs", CENTRE),
    "delta": PointField(lambda r: r.delta, "runs", CENTRE),
    "fraction_drifting": PointField(lambda r: r.state.state, "runs", FRACTION),
    "strain_per_cycle": PointField(lambda r: r.strain_per_cycle, "drifting", MEDIAN),
    "strain_per_cycle_gmean": PointField(lambda r: r.strain_per_cycle, "drifting", GMEAN),
    "drifting_replicas_needed": PointField(lambda r: r.strain_per_cycle, "drifting", NEEDED),
    "gamma_dot_inf": PointField(lambda r: r.gamma_dot_inf, "drifting", CENTRE),
    "eta_dem": PointField(lambda r: r.eta, "drifting", MEDIAN),
    "eta_dem_gmean": PointField(lambda r: r.eta, "drifting", GMEAN),
    "eta_pred": PointField(lambda r: r.eta_pred, "drifting", CENTRE),
    "ratio": PointField(lambda r: _ratio(r.eta, r.eta_pred), "drifting", CENTRE),
    "elastic_drift": PointField(lambda r: r.elastic_drift, "drifting", MEDIAN),
    "elastic_drift_letter": PointField(lambda r: r.elastic_drift_letter, "drifting", MEDIAN),
    "eta_pred_measured": PointField(lambda r: r.eta_pred_measured, "drifting", MEDIAN),
    "ratio_measured": PointField(lambda r: _ratio(r.eta, r.eta_pred_measured), "drifting", CENTRE),
    "periods": PointField(lambda r: r.periods if math.isfinite(r.periods) else None, "runs", CENTRE),
    "periods_range": PointField(lambda r: r.periods, "runs", RANGE),
    # T_obs with the letter's threshold where the fit-free prediction has one, else the fit's
    "T_obs_periods": PointField(lambda r: r.t_obs if r.t_obs else observation_periods(r.sigma_D, r.delta), "runs",
                                CENTRE),
    "drift_windows": PointField(lambda r: r.windows, "drifting", WINDOWS),
    "avalanches": PointField(lambda r: r.avalanches, "runs", TOTALS),
}


@dataclass(frozen=True)
class PointStats:
    """One modulation point over replicas (``summary.json`` ``points[*]`` replica fields): :data:`POINT_FIELDS` reduced.

    ``level``, ``delta_key``, ``freq`` name the point; ``states`` counts its
    runs by state, ``n_drifting`` those that drift; ``reason`` says why there are no drift statistics (no
    replica drifts).  Every other attribute is the field of
    :data:`POINT_FIELDS` of its name (SI units: Pa, Pa s, 1/s; strains 1).
    """

    level: float
    delta_key: float
    freq: float
    n_replicas: int
    states: dict[str, int]
    #: runs that drift (state ``drifting`` with a positive drift): the pool of the ``drifting`` fields
    n_drifting: int
    reason: str | None
    sigma0: float | None
    delta: float | None
    fraction_drifting: rp.Interval
    strain_per_cycle: rp.Interval
    strain_per_cycle_gmean: rp.Interval
    #: drifting replicas the strain per cycle's geometric-mean interval needs for +-``target`` (None: < 3 drift)
    drifting_replicas_needed: int | None
    gamma_dot_inf: float | None
    eta_dem: rp.Interval
    eta_dem_gmean: rp.Interval
    eta_pred: float | None
    ratio: float | None
    elastic_drift: rp.Interval
    elastic_drift_letter: rp.Interval
    eta_pred_measured: rp.Interval
    ratio_measured: float | None
    periods: float | None
    periods_range: list[float | None]
    T_obs_periods: float | None
    drift_windows: list[tuple[int, int, int, rp.Interval]]
    avalanches: tuple[int, int] | None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def reduce_point(runs: list[ReplicaRun], target: float) -> dict[str, Any]:
    """Every field of :data:`POINT_FIELDS` over one point's ``runs`` (``target``: the wanted relative half-width)."""
    pools = {"runs": runs, "drifting": [r for r in runs if r.drifting]}
    return {name: f.by.reduce([v for r in pools[f.over] if (v := f.of(r)) is not None], target)
            for name, f in POINT_FIELDS.items()}


def point_stats(runs: Iterable[ReplicaRun], *, target: float = 0.3) -> list[PointStats]:
    """Per-point statistics over replicas, one entry per (level, delta, frequency), sorted.

    ``target`` is the relative half-width wanted of each drifting point's
    strain per cycle (geometric mean); :attr:`PointStats.drifting_replicas_needed`
    says how many drifting replicas would give it at the scatter seen
    (:func:`vane_dem.measure.replicas.replicas_for_width`).
    """
    groups: dict[tuple, list[ReplicaRun]] = defaultdict(list)
    for r in runs:
        groups[(r.level, r.delta_key, r.freq)].append(r)
    out = []
    for (level, dk, f), rs in sorted(groups.items()):
        states = {s: sum(r.state.state == s for r in rs) for s in rp.STATES}
        n_drifting = sum(r.drifting for r in rs)
        reason = None if n_drifting else "no replica drifts at this point: no drift statistics"
        out.append(PointStats(level, dk, f, len(rs), states, n_drifting, reason, **reduce_point(rs, target)))
    return out


@dataclass(frozen=True)
class ReplicaField:
    """A study's field over its replicas: each replica's value from its results (None leaves it out), the reducer."""

    of: Callable[[Any], float | None]
    by: Reducer = MEDIAN


def _arrest(res, get) -> float | None:
    """``get(arrest)`` where there is a measurement from flow and it is finite, else None."""
    a = res.arrest_threshold
    if a is None:
        return None
    v = get(a)
    return v if math.isfinite(v) else None


def _fixed(res, name: str) -> float | None:
    ff = res.fit_fixed
    return None if ff is None or ff.result is None else getattr(ff, name).value


#: every field of the study over its replicas (each from a replica's StudyResults; ``G_inphase`` from its outcome)
REPLICA_FIELDS: dict[str, ReplicaField] = {
    "sigma_Y": ReplicaField(lambda r: r.threshold.sigma_Y.value),
    "G": ReplicaField(lambda r: r.fit.G.value),
    "a": ReplicaField(lambda r: r.fit.a.value),
    "r": ReplicaField(lambda r: r.fit.r.value),
    "sigma_D": ReplicaField(lambda r: r.fit.sigma_D.value),
    "sigma_D_measured": ReplicaField(lambda r: None if r.flow_threshold is None else r.flow_threshold.value),
    "sigma_D_arrest": ReplicaField(lambda r: _arrest(r, lambda a: a.value)),
    "threshold_hysteresis": ReplicaField(lambda r: None if r.flow_threshold is None else
                                         _arrest(r, lambda a: a.value / r.flow_threshold.value)),
    "arrest_history_ratio": ReplicaField(lambda r: _arrest(r, lambda a: a.history_ratio())),
    "fixed_a": ReplicaField(lambda r: _fixed(r, "a")),
    "fixed_sigma_D": ReplicaField(lambda r: _fixed(r, "sigma_D")),
    "G_free_over_lockin": ReplicaField(lambda r: r.free_over_fixed("G")),
    "sigma_D_free_over_fixed": ReplicaField(lambda r: r.free_over_fixed("sigma_D")),
}
#: the in-phase modulus is the replica's own lock-in, not a result of its fit
G_INPHASE = ReplicaField(lambda o: o.G_inphase)


def reduce_replicas(outcomes: list) -> dict[str, rp.Interval]:
    """Every field of :data:`REPLICA_FIELDS` (and ``G_inphase``) over the replicas with results."""
    out = {name: f.by.reduce([v for o in outcomes if (v := f.of(o.results)) is not None], 0.0)
           for name, f in REPLICA_FIELDS.items()}
    out["G_inphase"] = G_INPHASE.by.reduce([v for o in outcomes if (v := G_INPHASE.of(o)) is not None], 0.0)
    return out
