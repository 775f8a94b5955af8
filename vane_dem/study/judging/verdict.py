"""The verdict: for each claim of the letter, does this DEM agree, disagree, or is it not yet resolved?

Input: one :class:`ReplicaRun` per modulated run (a replica's packing at
one sigma0 level, one delta, one frequency), already classified
(:func:`vane_dem.study.judging.judge.run_state`).  Output: one
:class:`~vane_dem.measure.replicas.Claim` per claim (the per-point
statistics over replicas are declared in
:mod:`vane_dem.study.over_replicas.reducers`).  Pure functions; SI
units (Pa, Hz, 1/s, Pa s).

How each claim is measured (replicas are the independent unit throughout;
exponents are within-replica slopes, pooled over replicas):

* ``delta_exponent`` q = d ln(strain per cycle) / d ln delta at fixed sigma0
  level and frequency; the letter: 1.
* ``omega_exponent`` p = d ln(gamma_dot_inf) / d ln omega at fixed level and
  delta; the letter: 1 (a strain per cycle independent of omega).
* ``linear_in_R_sigma``: d ln(gamma_dot_inf) / d ln R_sigma over every point
  of a level; proportional through the origin means 1.
* ``eta_star_collapse``: eta* R_sigma, eta* = eta / sqrt(1 - sigma0^2 /
  sigma_D^2), compared between the highest and the lowest sigma0 level of
  each replica (their ratio; the letter: 1).
* ``eta_ratio``: eta_DEM / eta_pred, geometric mean per replica then over
  replicas, eta_pred = G / f* without a fit: the replica's lock-in modulus
  and its measured flow threshold (:mod:`vane_dem.measure.flow_threshold`);
  the letter: 1.
* ``eta_ratio_fit``: the same with eta_pred from the replica's fit (G fixed
  to the lock-in modulus): a cross-check, as good as the fit.
* ``sigma0_dependence``: d ln(elastic drift) / d ln(s / sqrt(1 - s^2)) across
  sigma0 levels at fixed delta / sigma0 and frequency, s = sigma0 / sigma_D
  measured, the elastic drift the strain per cycle over delta / G; the
  letter: 1.
* ``no_threshold``: the fraction drifting among decided runs at the smallest
  delta (:func:`vane_dem.measure.replicas.judge_no_threshold`).

A run drifts when its drift exceeds that of the same replica's unmodulated
hold (logarithmic creep alone) over the same window; only drifting runs
enter the drift statistics: arrested and drifting runs are different
populations.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ...measure import replicas as rp

#: claim names, in the order of the report's table
CLAIMS = ("linear_in_R_sigma", "delta_exponent", "omega_exponent", "eta_star_collapse", "eta_ratio", "no_threshold",
          "eta_ratio_fit", "sigma0_dependence")


@dataclass(frozen=True)
class ReplicaRun:
    """One modulated run of one replica, reduced to what the verdict needs.

    Attributes
    ----------
    replica : int
    level : float
        The sigma0 level as the study names it (a fraction of the replica's
        sigma_Y, or Pa).
    sigma0 : float
        This replica's mean stress at that level, Pa.
    delta_key : float
        delta as the study names it (a fraction of sigma0, or Pa).
    delta : float
        This run's amplitude, Pa.
    freq : float
        Hz.
    state : RunState
    gamma_dot_inf : float
        The run's linear-creep drift, 1/s (NaN where none); the state says
        whether it exceeds the hold's.
    R_sigma : float
        2 omega delta / pi, Pa/s.
    eta_pred : float or None
        The secular-drift prediction from this replica's fit, Pa s.
    sigma_D : float or None
        This replica's fitted threshold, Pa.
    periods : float
        Modulation periods the run held (a lengthened run more than the first
        segment, a run stopped once decided the whole periods it ran).
    eta_pred_measured : float or None
        The prediction without a fit (lock-in G, measured sigma_D), Pa s.
    elastic_drift, elastic_drift_letter : float or None
        The run's strain per cycle over delta / G, and the letter's value of it.
    s_factor : float or None
        s / sqrt(1 - s^2), s = sigma0 / measured sigma_D.
    windows : tuple of (int, int, float)
        The elastic drift over windows of periods ``[start, end)``
        (:mod:`vane_dem.measure.drift_course`).
    t_obs : float or None
        T_obs = sigma_D / delta with the letter's threshold, periods.
    full_length : bool
        The run was not stopped once decided (the drift's time course).
    avalanches : (int, int) or None
        Its periods that slipped, and the increments counted.
    model_windows : tuple of (int, int, float)
        A full-length run's: the simple model's elastic drift over the same
        windows, from the hold's state (:mod:`vane_dem.study.per_replica.settling`).
    """

    replica: int
    level: float
    sigma0: float
    delta_key: float
    delta: float
    freq: float
    state: rp.RunState
    gamma_dot_inf: float
    R_sigma: float
    eta_pred: float | None = None
    sigma_D: float | None = None
    periods: float = math.nan
    eta_pred_measured: float | None = None
    elastic_drift: float | None = None
    elastic_drift_letter: float | None = None
    s_factor: float | None = None
    windows: tuple[tuple[int, int, float], ...] = ()
    t_obs: float | None = None
    full_length: bool = False
    avalanches: tuple[int, int] | None = None
    model_windows: tuple[tuple[int, int, float], ...] = ()

    @property
    def drifting(self) -> bool:
        return self.state.state == "drifting" and self.gamma_dot_inf > 0

    @property
    def strain_per_cycle(self) -> float:
        """Excess strain per modulation cycle (dimensionless)."""
        return self.gamma_dot_inf / self.freq

    @property
    def eta(self) -> float:
        """sigma0 / gamma_dot_inf, Pa s (NaN unless drifting)."""
        return self.sigma0 / self.gamma_dot_inf if self.drifting else math.nan


def _exponent(runs: list[ReplicaRun], fixed, x, y) -> tuple[rp.Interval, int]:
    """Within-replica log-log slope of y on x at fixed ``fixed(run)``, averaged per replica, pooled over replicas."""
    per: dict[int, list[float]] = defaultdict(list)
    used = 0
    groups: dict[tuple, list[ReplicaRun]] = defaultdict(list)
    for r in runs:
        if r.drifting:
            groups[(r.replica, *fixed(r))].append(r)
    for (rep, *_), rs in groups.items():
        s = rp.log_slope([x(r) for r in rs], [y(r) for r in rs])
        if math.isfinite(s):
            per[rep].append(s)
            used += len(rs)
    # a replica with several groups (e.g. several frequencies) counts once: the mean of its slopes
    return rp.replica_mean([float(np.mean(v)) for v in per.values()], what="within-replica slope"), used


def _eta_star_ratio(runs: list[ReplicaRun]) -> tuple[rp.Interval, int]:
    """Per replica: eta* R_sigma at its highest sigma0 level over that at its lowest (geometric means)."""
    per: dict[int, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        if r.drifting and r.sigma_D and r.sigma0 < r.sigma_D:
            per[r.replica][r.level].append(math.log(r.eta / math.sqrt(1 - (r.sigma0 / r.sigma_D) ** 2) * r.R_sigma))
    ratios, used = [], 0
    for levels in per.values():
        if len(levels) >= 2:
            lo, hi = min(levels), max(levels)
            ratios.append(math.exp(np.mean(levels[hi]) - np.mean(levels[lo])))
            used += len(levels[hi]) + len(levels[lo])
    if not ratios:  # say why: a study of one sigma0 level (the demo) is the common case
        return rp.Interval(math.nan, math.nan, math.nan, method="no replica drifts at two sigma0 levels"), 0
    return rp.geometric_mean(ratios), used


def _eta_ratio(runs: list[ReplicaRun], pred=lambda r: r.eta_pred_measured) -> tuple[rp.Interval, int]:
    """eta_DEM / ``pred(run)``: geometric mean per replica, then over replicas."""
    per: dict[int, list[float]] = defaultdict(list)
    for r in runs:
        if r.drifting and pred(r) and pred(r) > 0:
            per[r.replica].append(math.log(r.eta / pred(r)))
    return rp.geometric_mean([math.exp(np.mean(v)) for v in per.values()]), sum(map(len, per.values()))


#: the window the drift's settling is measured from: periods [5, 10) of the modulation
SETTLE_FROM = (5, 10)


def settle_ratio(r: ReplicaRun, model: bool = False) -> float | None:
    """The elastic drift of a run's last window over that of periods [5, 10) (None without both, or a drift <= 0).

    ``model``: the same ratio of the model's windows for the run (:attr:`ReplicaRun.model_windows`).
    """
    windows = r.model_windows if model else r.windows
    by = {(a, b): x for a, b, x in windows}
    first = by.get(SETTLE_FROM)
    if first is None or not windows or windows[-1][0] <= SETTLE_FROM[0]:
        return None
    last = windows[-1][2]
    return last / first if first > 0 and last > 0 else None


def drift_settled(runs: list[ReplicaRun], model: bool = False) -> tuple[rp.Interval, int]:
    """The full-length drifting runs' :func:`settle_ratio`: geometric mean per replica, then over replicas."""
    per: dict[int, list[float]] = defaultdict(list)
    for r in runs:
        q = settle_ratio(r, model) if r.full_length and r.drifting else None
        if q is not None:
            per[r.replica].append(math.log(q))
    return rp.geometric_mean([math.exp(np.mean(v)) for v in per.values()]), sum(map(len, per.values()))


def claims(runs: Iterable[ReplicaRun], *, exponent_tolerance: float = 0.3, ratio_tolerance: float = 2.0) -> list[rp.Claim]:
    """One :class:`~vane_dem.measure.replicas.Claim` per entry of :data:`CLAIMS`, and ``drift_settled`` where asked.

    ``drift_settled`` is judged only where the study ran full-length runs
    (``[study] full_length_point``): their last window's elastic drift over
    that of periods 5-10 (:func:`settle_ratio`), geometric mean per replica
    then over replicas; 1 means the drift is there from the first periods
    and stays (agrees within ``ratio_tolerance``), the secular-drift
    scenario's stack-up makes it grow over T_obs.

    Parameters
    ----------
    runs : iterable of ReplicaRun
    exponent_tolerance : float
        An exponent agrees when its interval contains the letter's value and
        lies within +- this.
    ratio_tolerance : float
        A ratio agrees when its interval contains 1 and lies within a factor
        of this.
    """
    runs = list(runs)
    lt = math.log(ratio_tolerance)
    q, nq = _exponent(runs, lambda r: (r.level, r.freq), lambda r: r.delta, lambda r: r.strain_per_cycle)
    p, np_ = _exponent(runs, lambda r: (r.level, r.delta_key), lambda r: 2 * math.pi * r.freq,
                       lambda r: r.gamma_dot_inf)
    lin, nl = _exponent(runs, lambda r: (r.level,), lambda r: r.R_sigma, lambda r: r.gamma_dot_inf)
    star, ns = _eta_star_ratio(runs)
    ratio, nr = _eta_ratio(runs)
    ratio_fit, nrf = _eta_ratio(runs, lambda r: r.eta_pred)
    letter_runs = [r for r in runs if r.s_factor and r.elastic_drift]
    s_dep, nsd = _exponent(letter_runs, lambda r: (r.delta_key, r.freq), lambda r: r.s_factor,
                           lambda r: r.elastic_drift)
    settled, n_settled = drift_settled(runs)
    decided = [r for r in runs if r.state.state in ("drifting", "arrested")]
    smallest = min((r.delta_key for r in decided), default=math.nan)
    at_small = [r for r in decided if r.delta_key == smallest]
    frac = rp.fraction_ci(sum(r.state.state == "drifting" for r in at_small), len(at_small))
    d_pa = float(np.median([r.delta for r in at_small])) if at_small else math.nan
    return [
        rp.judge("linear_in_R_sigma", lin, 1.0, tolerance=exponent_tolerance, n_runs=nl,
                 what="d ln gamma_dot_inf / d ln R_sigma"),
        rp.judge("delta_exponent", q, 1.0, tolerance=exponent_tolerance, n_runs=nq, what="q"),
        rp.judge("omega_exponent", p, 1.0, tolerance=exponent_tolerance, n_runs=np_, what="p"),
        rp.judge("eta_star_collapse", star, 1.0, tolerance=lt, n_runs=ns, log=True,
                 what="eta* R_sigma, highest over lowest sigma0"),
        rp.judge("eta_ratio", ratio, 1.0, tolerance=lt, n_runs=nr, log=True,
                 what="eta_DEM / eta_pred (measured G and sigma_D, no fit)"),
        rp.judge_no_threshold(frac, d_pa),
        rp.judge("eta_ratio_fit", ratio_fit, 1.0, tolerance=lt, n_runs=nrf, log=True,
                 what="eta_DEM / eta_pred of the fit"),
        rp.judge("sigma0_dependence", s_dep, 1.0, tolerance=exponent_tolerance, n_runs=nsd,
                 what="d ln(elastic drift) / d ln(s / sqrt(1 - s^2))"),
    ] + ([] if not any(r.full_length for r in runs) else [
        rp.judge("drift_settled", settled, 1.0, tolerance=lt, n_runs=n_settled, log=True,
                 what="elastic drift of the last window over periods 5-10 (full-length runs)")])
