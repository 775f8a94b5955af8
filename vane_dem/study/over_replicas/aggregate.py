"""From each replica's results to the study's replica-level numbers and its verdict.

Each replica is a complete single-packing study (:class:`StudyResults`).
Here every modulated run is classified against its own replica's hold
(:func:`vane_dem.study.judging.judge.run_state`), the in-phase modulus of
each replica is measured by a lock-in at the modulation frequency, and the
verdict (:mod:`vane_dem.study.judging.verdict`) is taken over replicas.  Pure
functions of results; SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


from ...measure import replicas as rp
from ..judging import judge
from ..specify.plan import RunSpec
from ..per_replica.results import ModulatedPoint, PointPrediction, StudyResults
from ..specify.spec import StudySpec
from ..judging.verdict import ReplicaRun, claims
from .reducers import PointStats, point_stats, reduce_replicas


@dataclass(frozen=True)
class ReplicaOutcome:
    """One replica: its index, seed and results, or why it has none.

    Attributes
    ----------
    index, seed : int
    results : StudyResults or None
    G_inphase : float
        Median over its modulated runs of the lock-in G' (Pa), NaN without one.
    reason : str or None
        Why the replica has no results (no sigma_Y, an impossible point).
    """

    index: int
    seed: int
    results: StudyResults | None
    G_inphase: float
    reason: str | None = None


@dataclass(frozen=True)
class Aggregate:
    """Everything the top-level summary and report say about the replicas.

    The intervals are the study's fields over its replicas, each reduced as
    :data:`vane_dem.study.over_replicas.reducers.REPLICA_FIELDS` declares.

    Attributes
    ----------
    spec : StudySpec
    replicas : tuple of ReplicaOutcome
    runs : tuple of ReplicaRun
        Every modulated run, classified.
    points : tuple of PointStats
    claims : tuple of Claim
    G_inphase : Interval
        Median over replicas of each replica's in-phase modulus, Pa.
    sigma_Y, G, a, r, sigma_D : Interval
        Medians over replicas of each replica's threshold and fitted parameters (the free fit).
    sigma_D_measured : Interval
        The measured flow thresholds' median over replicas (Pa).
    sigma_D_arrest, threshold_hysteresis, arrest_history_ratio : Interval
        The dynamical thresholds from flow (Pa), their ratio to the
        from-rest ones, and the last flow history's over the first's: medians over replicas.
    fixed_a, fixed_sigma_D : Interval
        The same for the fit with G fixed to each replica's G' (what eta_pred comes from).
    G_free_over_lockin, sigma_D_free_over_fixed : Interval
        Medians over replicas of how the free fit differs from the fixed-G one.
    """

    spec: StudySpec
    replicas: tuple[ReplicaOutcome, ...]
    runs: tuple[ReplicaRun, ...]
    points: tuple[PointStats, ...]
    claims: tuple[rp.Claim, ...]
    G_inphase: rp.Interval
    sigma_Y: rp.Interval
    G: rp.Interval
    a: rp.Interval
    r: rp.Interval
    sigma_D: rp.Interval
    sigma_D_measured: rp.Interval
    sigma_D_arrest: rp.Interval
    threshold_hysteresis: rp.Interval
    arrest_history_ratio: rp.Interval
    fixed_a: rp.Interval
    fixed_sigma_D: rp.Interval
    G_free_over_lockin: rp.Interval
    sigma_D_free_over_fixed: rp.Interval


def replica_points(index: int, res: StudyResults) -> list[ReplicaRun]:
    """Every modulated run of one replica as a classified :class:`ReplicaRun`."""
    by_name = {r.name: r for r in res.runs}
    sigma_D = res.predicting_fit.sigma_D.value  # the threshold of the fit that predicts eta
    out = []
    free = {f.name: f for f in res.fit_free}
    for p, q in res.compared():
        run = by_name[p.name]
        ff = free.get(p.name)
        state = judge.run_state(res.spec, p)
        # the hold decides the state (is there a drift beyond log creep?); the drift itself is the run's own
        # linear-creep rate, as the letter measures it: subtracting the hold's decaying rate would bias the
        # exponents at finite times (at small delta the hold's rate is a larger share of the drift)
        gdot = p.drift.gamma_dot_inf if p.drift is not None else float("nan")
        out.append(ReplicaRun(index, run.level, p.sigma0, run.delta_key, p.delta, p.freq, state, gdot, p.R_sigma,
                              _eta_pred(q), sigma_D, periods_held(run, p),
                              *((None,) * 4 if ff is None else
                                (ff.eta_pred, ff.elastic_drift, ff.elastic_drift_letter, ff.s_factor)),
                              windows=() if ff is None else ff.windows, t_obs=None if ff is None else ff.t_obs,
                              full_length=run.full_length,
                              avalanches=None if p.avalanches is None else (p.avalanches.count,
                                                                            p.avalanches.periods),
                              model_windows=() if ff is None else ff.model_windows))
    return out


def periods_held(run: RunSpec, p: ModulatedPoint) -> float:
    """Modulation periods a run held: as planned, or the whole periods it ran where it stopped once decided."""
    return p.stopped_periods if p.stopped_periods is not None else run.freq * run.scene.protocol.modulation_time


def _eta_pred(q: PointPrediction) -> float | None:
    return q.eta_pred if q.eta_pred is not None and math.isfinite(q.eta_pred) else None


def inphase_modulus(res: StudyResults) -> float:
    """A replica's in-phase modulus G' (Pa): median over its modulated runs (:func:`vane_dem.study.per_replica.analyse.measure_inphase`)."""
    return res.inphase.estimate if res.inphase is not None else math.nan


def aggregate(spec: StudySpec, replicas: list[ReplicaOutcome]) -> Aggregate:
    """The replica-level statistics and the verdict of a study's replicas."""
    done = [o for o in replicas if o.results is not None]
    runs = [rp_ for o in done for rp_ in replica_points(o.index, o.results)]

    return Aggregate(
        spec=spec, replicas=tuple(replicas), runs=tuple(runs), points=tuple(point_stats(runs, target=spec.target_ci)),
        claims=tuple(_with_fit_convergence(claims(runs, exponent_tolerance=spec.exponent_tolerance,
                                                  ratio_tolerance=spec.ratio_tolerance), done)),
        **reduce_replicas(done))


def _with_fit_convergence(cs: list[rp.Claim], done: list[ReplicaOutcome]) -> list[rp.Claim]:
    """The claims, ``eta_ratio_fit``'s ``why`` saying how many of the fits it rests on converged."""
    fits = [o.results.predicting_fit.result for o in done]
    ok = sum(f is not None and f.success for f in fits)
    note = f"; {ok} of {len(fits)} replicas' fits converged" + ("" if ok == len(fits) else
                                                                  " (the others stopped at their budget)")
    return [replace(c, why=c.why + note) if c.name == "eta_ratio_fit" else c for c in cs]
