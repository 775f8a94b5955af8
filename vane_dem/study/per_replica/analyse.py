"""The study's analysis: each stage a function of the records that returns a typed result.

Stages, in order (:func:`analyse` runs them all):

1. :func:`measure_threshold` -- sigma_Y from the ramp;
2. :func:`measure_creep` -- the log-creep law of each hold;
3. :func:`measure_points` -- the secular drift gamma_dot_inf of each
   modulated run, its interval and eta_DEM = sigma0 / gamma_dot_inf;
4. :func:`fit_fluidity` -- the fluidity model over creep and modulated records together, free,
   and with G fixed to the lock-in modulus of :func:`measure_inphase`
   (with its cost profile in sigma_D, :func:`sigma_D_profile`);
5. :func:`predict_points` -- the secular-drift prediction (from the fixed-G fit where there is
   one, from the free fit too for comparison) and the ratio eta_DEM / eta_pred;
6. :func:`fit_fig3_lines` -- gamma_dot_inf versus R_sigma per sigma0;
7. :func:`vane_dem.study.per_replica.events.measure_rearrangements` -- D2min events, where the runs dumped grains.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ... import dem, storage
from ...measure import creep, fit, threshold
from ...measure import replicas as rp
from ...measure import drift_course
from ...measure.arrest import ArrestThreshold, letter_threshold
from ...measure.flow_threshold import FlowThreshold, at_rest
from ...errors import InputError, RunError
from ...fluidity import theory
from ...scene import Scene
from . import events, settling
from ..specify.plan import CREEP, MODULATED, RAMP, RunSpec, creep_name, f0_group
from .results import (
    NO_FIT_RECORDS,
    CreepHoldFit,
    Fig3LineFit,
    FitFreePoint,
    FitStartInfo,
    FitSummary,
    ModulatedPoint,
    PointPrediction,
    RunInfo,
    SigmaDProfileScan,
    StudyResults,
    Threshold,
    Value,
)
from ..specify.spec import PERIOD_MEAN, StudySpec

Records = dict[str, storage.Record]


def read_records(runs: list[RunSpec], run_dir: Path) -> Records:
    """The complete records of ``runs`` in ``run_dir`` (missing, unreadable or unfinished ones left out)."""
    recs: Records = {}
    for r in runs:
        p = run_dir / f"{r.name}.h5"
        if p.is_file():
            try:
                rec = storage.read_record(p)
            except (OSError, ValueError, KeyError):
                continue
            if rec.outcome.complete:
                recs[r.name] = rec
    return recs


def measure_threshold(sc: Scene, spec: StudySpec, recs: Records) -> Threshold:
    """sigma_Y (Pa): the stress when gamma first exceeds ``threshold_strain`` on the ramp."""
    ramp = recs.get(RAMP)
    sy = threshold.threshold_stress(ramp, spec.threshold_strain) if ramp is not None else float("nan")
    resolution = spec.threshold_ramp_rate * sc.sampling.interval
    reason = ("the threshold ramp failed" if ramp is None else
              f"gamma never exceeded {spec.threshold_strain} below {spec.threshold_sigma_max} Pa")
    method = (f"stress ramp at {spec.threshold_ramp_rate:g} Pa/s, sigma when gamma > {spec.threshold_strain:g}; "
              "stderr = sampling resolution only")
    # a sample grid that steps sigma by `resolution` places sigma_Y uniformly within one step
    return Threshold(Value.of(sy, resolution / math.sqrt(12.0), "Pa", reason, method), resolution)


def measure_creep(spec: StudySpec, runs: list[RunSpec], recs: Records) -> tuple[CreepHoldFit, ...]:
    """The log-creep law of every hold with a complete record."""
    out = []
    for r in runs:
        if r.role != CREEP or r.name not in recs:
            continue
        t, g = recs[r.name]["time"], recs[r.name]["gamma"]
        t_load = r.scene.ramp_time
        out.append(CreepHoldFit(r.name, r.sigma0, creep.log_creep(t, g, t_load), float(g[-1]),
                                float(np.interp(t_load + spec.t_w, t, g))))
    return tuple(out)


def rms_rate(t: np.ndarray, s: np.ndarray, t0: float, t1: float) -> float:
    """RMS of the stress rate between t0 and t1 (Pa/s), from the samples as linearly interpolated."""
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    tt, ss = t[sel], s[sel]
    if len(tt) < 3:
        return float("nan")
    rate = np.diff(ss) / np.diff(tt)
    w = np.diff(tt)
    return float(np.sqrt(np.sum(w * rate**2) / np.sum(w)))


def carried_on(hold: storage.Record, t_end: float, dt: float) -> tuple[np.ndarray, np.ndarray, float | None]:
    """A hold's time (s) and strain, carried on constant from its last sample to ``t_end`` (s) where it ended at
    rest before then (samples every ``dt`` s); and the time its record ends at where so carried, else None."""
    t, g = np.asarray(hold["time"], dtype=float), np.asarray(hold["gamma"], dtype=float)
    if not (at_rest(hold.status) and len(t) and t_end > t[-1] + 0.5 * dt):
        return t, g, None
    held_to = float(t[-1])
    n = int(math.ceil((t_end - held_to) / dt - 1e-9))
    return (np.concatenate([t, held_to + dt * np.arange(1, n + 1)]), np.concatenate([g, np.full(n, g[-1])]),
            held_to)


def baseline(run: RunSpec, cr: storage.Record | None, de: creep.DriftEstimate,
             spec: StudySpec) -> tuple[creep.DriftEstimate | None, float | None]:
    """The creep hold's drift over the modulated run's window: what logarithmic creep alone gives there.

    Where the hold ended at rest (:mod:`vane_dem.study.running.rest`) before the
    window does, its strain is carried on, constant, from its last sample,
    and the floor's interval is widened to at least
    :attr:`~vane_dem.study.specify.spec.StudySpec.rest_bound` (1/s) about its rate.

    Returns
    -------
    (DriftEstimate or None, float or None)
        The floor (None without a hold, or too short a window), and the
        time (s) the hold's record ends at where its strain was carried on
        (None where the hold covered the window).
    """
    if cr is None:
        return None, None
    t, g, held_to = carried_on(cr, de.t_end, run.scene.sampling.interval)
    try:
        base = creep.drift_rate(t, g, de.t_start, 1.0 / run.freq, t_end=de.t_end, detect=False, seed=run.scene.seed)
    except InputError:
        return None, held_to
    if held_to is not None:
        bound = spec.rest_bound
        half = max(0.5 * (base.ci[1] - base.ci[0]), bound)
        base = replace(base, ci=(base.gamma_dot_inf - half, base.gamma_dot_inf + half), resolution=half,
                       resolved=False, note=f"the hold ended at rest at t = {held_to:.4g} s; its strain carried on, "
                                            f"its rate known to +-{bound:.2g} 1/s")
    return base, held_to


def measure_point(run: RunSpec, rec: storage.Record, creep_rec: storage.Record | None, spec: StudySpec,
                  waveform: str) -> ModulatedPoint:
    """gamma_dot_inf of one modulated record, its interval, and eta_DEM where the drift is resolved."""
    t, g, s = rec["time"], rec["gamma"], rec["sigma"]
    t_m = dem.drive.modulation_start(run.scene)
    t_end = t_m + run.scene.protocol.modulation_time  # the run's own length: a lengthened run is longer
    de = creep.drift_rate(t, g, t_m, 1.0 / run.freq, t_end=t_end, seed=run.scene.seed)
    # the stress rate over whole periods only: a partial period would bias the RMS of a triangle
    n_per = int(math.floor((min(t_end, t[-1]) - t_m) * run.freq + 1e-9))
    sdot = rms_rate(t, s, t_m, t_m + n_per / run.freq)
    sel = (t >= t_m) & (t <= t_end)
    # a complete record reaches its planned end to within a sample; one stopped once decided ends a period short
    stopped = float(n_per) if t[-1] < t_end - 2.0 * run.scene.sampling.interval else None
    base, held_to = baseline(run, creep_rec, de, spec)
    windows, slips = drift_course.time_course(t, g, t_m, 1.0 / run.freq, t_end)
    common = dict(name=run.name, sigma0=run.sigma0, delta=run.delta, freq=run.freq, waveform=waveform,
                  R_sigma=theory.r_sigma(run.delta, run.freq), drift=de, sigma_dot_rms=sdot,
                  delta_recorded=float(0.5 * np.ptp(s[sel])) if sel.any() else None,
                  creep_baseline=base, baseline_held_to=held_to, stopped_periods=stopped,
                  windows=windows, avalanches=slips)
    if de.resolved:
        eta = run.sigma0 / de.gamma_dot_inf
        return ModulatedPoint(**common, eta_dem=eta, eta_dem_stderr=eta * de.stderr / de.gamma_dot_inf,
                              eta_dem_ci=(run.sigma0 / de.ci[1], run.sigma0 / de.ci[0]))
    # an unresolved drift gives no viscosity (it would be the noise's); its interval still bounds it
    return ModulatedPoint(**common, eta_dem_reason=de.note,
                          eta_dem_lower_bound=run.sigma0 / de.ci[1] if de.ci[1] > 0 else None)


def measure_points(sc: Scene, spec: StudySpec, runs: list[RunSpec], recs: Records,
                   info: dict[str, RunInfo]) -> tuple[ModulatedPoint, ...]:
    """Every modulated run: measured, or failed with the run's error."""
    out = []
    for r in runs:
        if r.role != MODULATED:
            continue
        rec = recs.get(r.name)
        if rec is None:
            ri = info.get(r.name)
            err = (ri.error if ri is not None else None) or "no complete record"
            out.append(ModulatedPoint(r.name, r.sigma0, r.delta, r.freq, sc.atwood.waveform,
                                      theory.r_sigma(r.delta, r.freq), reason=f"run failed: {err}",
                                      outcome=ri.outcome if ri is not None else None))
            continue
        out.append(measure_point(r, rec, recs.get(creep_name(r.sigma0)), spec, sc.atwood.waveform))
    return tuple(out)


def fine_stress(sc: Scene, t: np.ndarray, sigma: np.ndarray, per_sample: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """The applied stress on a grid finer than the record (the drive law), checked against the record.

    The recorded samples miss the corners of a triangle; LAMMPS applies the
    law at every step, so the law on a fine grid is the stress the grains
    actually felt.  Falls back to the samples if the two disagree.

    Returns
    -------
    (t, sigma) : arrays
        Times (s) and stress (Pa).
    """
    tf = np.linspace(t[0], t[-1], (len(t) - 1) * per_sample + 1)
    sf = dem.drive.applied_torque(sc, tf) * sc.stress_per_torque
    check = dem.drive.applied_torque(sc, t) * sc.stress_per_torque
    if np.allclose(check, sigma, rtol=1e-7, atol=1e-9 * max(1.0, float(np.max(np.abs(sigma))))):
        return tf, sf
    return t, sigma


def fit_bins(r: RunSpec, t0: float, t1: float) -> np.ndarray:
    """Edges (s) of the bins a ``period_mean`` fit averages run ``r``'s strain over, from ``t0`` to ``t1`` (s).

    :func:`vane_dem.measure.fit_data.hold_and_period_bins` from the run's load
    and, for a modulated run, its modulation's start and frequency.
    """
    mod = r.role == MODULATED and r.freq > 0
    return fit.hold_and_period_bins(r.scene.ramp_time, t0, t1, dem.drive.modulation_start(r.scene) if mod else t1,
                                    r.freq if mod else 0.0)


def fit_inputs(sc: Scene, spec: StudySpec, runs: list[RunSpec], recs: Records) -> tuple[list[fit.FitRecord], list[float]]:
    """The fit windows of the creep and modulated records, and the elastic moduli of the modulated ones (Pa).

    The first ``fit_skip`` after the load is left out: a step load rings the
    vane and the packing (inertia, elastic waves), which the fluidity model --
    first order in time, no inertia -- cannot follow; fitted through, that
    transient dominates the residuals and leaves G and a degenerate along
    G a ~ const.  The fluidity at the window's start is fitted instead, one
    per sigma0: runs loaded alike from the same packing have the same record
    until the modulation starts.
    """
    frecs, moduli = [], []
    for r in runs:
        if r.role == RAMP or r.name not in recs:
            continue
        rec = recs[r.name]
        t, s, g = rec["time"], rec["sigma"], rec["gamma"]
        sel = t >= r.scene.ramp_time + max(spec.fit_skip, sc.sampling.interval * 0.5)
        if sel.sum() < 8:
            continue
        ts, ss = fine_stress(r.scene, t[sel], s[sel])
        bins = fit_bins(r, float(t[sel][0]), float(t[-1])) if spec.fit_target == PERIOD_MEAN else None
        frecs.append(fit.FitRecord(r.name, t[sel], s[sel], g[sel], 0.0, r.role, ts, ss, f0_group=f0_group(r.sigma0),
                                   bins=bins))
        if r.role == MODULATED:
            moduli.append(fit.elastic_modulus_guess(t, s, g, dem.drive.modulation_start(r.scene), 1.0 / r.freq))
    return frecs, [x for x in moduli if math.isfinite(x) and x > 0]


def _start_modulus(moduli: list[float], spec: StudySpec, creeps: tuple[CreepHoldFit, ...]) -> float:
    """Starting G (Pa): the median in-phase elastic modulus, else sigma0 over the creep strain."""
    if moduli:
        return float(np.median(moduli))
    if creeps:
        return float(max(spec.sigma0) / max(1e-6, max(abs(c.gamma_end) for c in creeps)))
    return 1e-3  # as the study always did; reached only when no modulated run gave a modulus and no hold exists


def measure_inphase(runs: list[RunSpec], recs: Records) -> tuple[rp.Interval, rp.Interval]:
    """The lock-in moduli at each modulated run's frequency: G' and the Maxwell modulus |G*|^2 / G' (Pa).

    Over whole periods from the modulation's start to the run's end
    (:func:`vane_dem.measure.replicas.lock_in`); each is the median over
    the runs with its order-statistic interval (the runs of one packing
    scatter less than packings do: the replica-level interval is the
    headline).  Why the second: the fluidity model is a Maxwell element of
    modulus G and relaxation rate f, whose G' = G w^2 / (w^2 + f^2) and
    G'' = G w f / (w^2 + f^2); so G = (G'^2 + G''^2) / G' exactly, while G'
    alone is low by (f / w)^2 -- the modulus the fit is held to.
    """
    gp, gm = [], []
    for r in runs:
        rec = recs.get(r.name)
        if r.role != MODULATED or rec is None:
            continue
        li = rp.lock_in(rec["time"], rec["sigma"], rec["gamma"], r.freq, dem.drive.modulation_start(r.scene))
        if math.isfinite(li.G_storage) and li.G_storage > 0 and math.isfinite(li.G_loss):
            gp.append(li.G_storage)
            gm.append((li.G_storage**2 + li.G_loss**2) / li.G_storage)
    a, b = rp.replica_median(gp), rp.replica_median(gm)
    return (replace(a, method=f"lock-in G' at the modulation frequency, {a.method} (over runs)"),
            replace(b, method=f"lock-in |G*|^2 / G' (the Maxwell modulus), {b.method} (over runs)"))


def _optimum(fs: FitSummary | None) -> tuple[np.ndarray, ...]:
    """The full parameter vector where fit ``fs`` ended, as a start for another fit (none without one)."""
    f = fs.result if fs is not None else None
    if f is None:
        return ()
    return (fit.optimum_vector(f),)


def fit_a_starts(spec: StudySpec) -> tuple[float | None, ...]:
    """The starting ``a`` of each start (None: the best of the grid and the creep slopes).

    On period means the cost has a narrow basin at small a (a slow approach to
    the secular fluidity) beside a wide one at large a and sigma_D (no drift
    at all), and which a start falls into depends on its a: a decade grid.
    """
    return (None, 0.1, 0.3, 1.0, 3.0) if spec.fit_target == PERIOD_MEAN else (None, 3.0)


#: a period-mean fit searches sigma_D up to this many times the threshold ramp's ceiling (the study's stress scale)
SIGMA_D_MAX = 10.0
#: evaluations each start of a period-mean fit gets before the lowest-cost one is continued
SCREEN_EVALUATIONS = 15


def fit_tolerance(spec: StudySpec) -> float:
    """The fit's convergence criterion (scipy's ftol = xtol = gtol) for the study's fit target.

    On every sample, 1e-10, as the fit always had.  On period means, 1e-4:
    the cost is then a sum over a few hundred means whose scatter is the
    DEM's own (reduced chi^2 10-100 in the letter study), and a step that
    changes it by 1e-4 of itself changes it by well under 1 % of what moves
    sigma_D across its 95 % profile interval (1.92 chi^2_red inflation^2) --
    a tighter test only walks a flat valley until the budget runs out.
    """
    return 1e-4 if spec.fit_target == PERIOD_MEAN else 1e-10


def fit_fluidity(sc: Scene, spec: StudySpec, runs: list[RunSpec], recs: Records, thr: Threshold,
                 creeps: tuple[CreepHoldFit, ...], G_fixed: float | None = None,
                 sigma_D_measured: float | None = None, seed: FitSummary | None = None) -> FitSummary:
    """The fluidity fit (G, a, r and one initial fluidity per sigma0) over creep and modulated records.

    With ``G_fixed`` (Pa, the lock-in modulus of :func:`measure_inphase`) G is held there and a,
    sigma_D and the initial fluidities are fitted (:func:`vane_dem.measure.fit.fit_records`, ``fix_G``).
    On period means (``study.fit_target``) every start is screened for :data:`SCREEN_EVALUATIONS`
    evaluations and the lowest-cost one alone continued to convergence
    (:func:`vane_dem.measure.fit.fit_multistart`, ``screen``), and there are more starts:
    ``sigma_D_measured`` (Pa, the packing's probed flow threshold) -- the fit is then a cross-check
    of the measurement, and it says whether the records want another threshold -- and ``seed``, a
    fit of the same records (the one with G held): this fit then ends no higher than it.  On every
    sample both are ignored (each start there costs its whole budget).
    """
    frecs, moduli = fit_inputs(sc, spec, runs, recs)
    period = spec.fit_target == PERIOD_MEAN
    # on every sample a start costs its whole budget: the starts as they were
    measured = sigma_D_measured if period and sigma_D_measured and sigma_D_measured > max(spec.sigma0) else None
    seeds = _optimum(seed) if period else ()
    G0 = _start_modulus(moduli, spec, creeps) if G_fixed is None else G_fixed
    sy = thr.sigma_Y.value
    sD0 = max(sy if sy is not None else 0.0, 1.5 * max(spec.sigma0))
    slopes = {c.sigma0: c.log_creep.c1 for c in creeps
              if c.log_creep.c1 is not None and math.isfinite(c.log_creep.c1)}
    fres, error = None, None
    t0 = time.perf_counter()
    if frecs:
        try:
            # starting thresholds: just above the largest held stress, sigma_Y, and well above it
            starts = sorted({1.15 * max(spec.sigma0), sD0, 3.0 * sD0} | ({measured} if measured else set()))
            fres = fit.fit_multistart(frecs, G0=G0, sigma_D0s=starts, a0s=fit_a_starts(spec), max_nfev=spec.fit_evaluations,
                                      screen=SCREEN_EVALUATIONS if period else None, x_starts=seeds,
                                      sigma_D_max=SIGMA_D_MAX * spec.threshold_sigma_max if period else None,
                                      creep_slopes=slopes, fix_G=G_fixed is not None,
                                      max_samples=spec.fit_samples or None, tol=fit_tolerance(spec))
        except (InputError, RunError, np.linalg.LinAlgError, ValueError) as exc:
            error = str(exc)
    wall = time.perf_counter() - t0
    start = FitStartInfo(
        G0, sD0, fres.start.a if fres else None,
        ("held fixed: the lock-in |G*|^2 / G' of the modulated runs (median over runs)" if G_fixed is not None else
         "in-phase elastic response to the modulation (median over runs)" if moduli else "sigma0 / creep strain"),
        "multistart: 1.15 max sigma0, max(sigma_Y, 1.5 max sigma0) and 3x that"
        + (", and the measured sigma_D" if measured else "")
        + ", each with a0 = " + ", ".join("auto" if a is None else f"{a:g}" for a in fit_a_starts(spec))
        + (f"; each start screened for {SCREEN_EVALUATIONS} evaluations, the lowest-cost one continued"
           if period else "")
        + ("; and where the fit with G held ended" if seeds else ""),
        "lowest start cost of a grid and of the creep log-slopes (gamma ~ s gamma_c / (a (1 - s^2)) ln t)",
        spec.fit_skip)
    if fres is None:
        reason = error or NO_FIT_RECORDS
        G, a, r, sD = (Value.of(None, None, u, reason) for u in ("Pa", "1", "1", "Pa"))
        curves = {}
    else:
        G, a, r = (Value.of(getattr(fres, k), fres.stderr[k], u) for k, u in (("G", "Pa"), ("a", "1"), ("r", "1")))
        sD = Value.of(fres.sigma_D, fres.stderr["sigma_D"], "Pa", method="G sqrt(a/r) of the fit")
        curves = {fr.name: fit.fitted_curve(fres, fr) for fr in frecs}
    return FitSummary(fres, tuple(frecs), curves, start, error, wall, G, a, r, sD, spec.fit_target, fit_tolerance(spec))


#: the profile's grid: this many thresholds, log-spaced over these factors of the fixed-G optimum
PROFILE_POINTS, PROFILE_SPAN = 15, (0.6, 2.5)


def sigma_D_profile(fs: FitSummary, spec: StudySpec) -> SigmaDProfileScan | None:
    """The cost profile in sigma_D of the fit with G fixed, and the 95 % interval it bounds (None without that fit).

    The grid stays above the largest held stress (below it the model flows
    under the hold); the interval's ends are interpolated in ln sigma_D.
    """
    f = fs.result
    if f is None:
        return None
    lo = max(PROFILE_SPAN[0] * f.sigma_D, 1.02 * max(spec.sigma0))
    grid = np.unique(np.append(np.geomspace(lo, PROFILE_SPAN[1] * f.sigma_D, PROFILE_POINTS), f.sigma_D))
    cost = fit.cost_profile(list(fs.records), G=f.G, sigma_Ds=grid, sigma_D=f.sigma_D, a0=f.a, f0_groups=f.f0_groups,
                            max_nfev=max(10, spec.fit_evaluations // 4), max_samples=spec.fit_samples or None)
    dc = 0.5 * 3.841 * f.chi2_red * f.inflation**2
    best = float(np.nanmin(cost)) if np.isfinite(cost).any() else math.nan
    return SigmaDProfileScan(f.G, tuple(map(float, grid)), tuple(map(float, cost)), dc,
                             _crossings(np.log(grid), cost, min(best, f.cost) + dc))


def _crossings(x: np.ndarray, y: np.ndarray, level: float) -> tuple[float | None, float | None]:
    """exp of where y (NaN-free around its minimum) rises through ``level`` on each side; None if it does not."""
    ok = np.isfinite(y)
    if not ok.any():
        return None, None
    x, y = x[ok], y[ok]
    i = int(np.argmin(y))
    out: list[float | None] = []
    for rng in (range(i, 0, -1), range(i, len(y) - 1)):
        hit = None
        for j in rng:
            k = j - 1 if rng.step < 0 else j + 1
            if y[k] >= level > y[j]:
                hit = math.exp(x[j] + (level - y[j]) / (y[k] - y[j]) * (x[k] - x[j]))
                break
        out.append(hit)
    return out[0], out[1]


def dln_eta_pred(fres: fit.FitResult, sigma0: float, sdot: float) -> float:
    """Standard error of ln eta_pred from the fit covariance (delta method, numerical gradient)."""
    x0 = np.log([fres.G, fres.a, fres.r])

    def ln_eta(x):
        G, a, r = np.exp(x)
        sD = G * math.sqrt(a / r)
        if sigma0 >= sD:
            return float("nan")
        return math.log(G * sD * math.sqrt(1 - (sigma0 / sD) ** 2) / sdot)

    grad = np.zeros(3)
    for i in range(3):
        h = np.zeros(3)
        h[i] = 1e-6
        grad[i] = (ln_eta(x0 + h) - ln_eta(x0 - h)) / 2e-6
    v = float(grad @ fres.cov_log @ grad)
    return math.sqrt(v) if math.isfinite(v) and v >= 0 else float("nan")


def predict_point(p: ModulatedPoint, fs: FitSummary) -> PointPrediction:
    """The fitted model's secular-drift prediction at one point, and eta_DEM / eta_pred."""
    fres = fs.result
    if fres is None or not p.complete or not (p.sigma_dot_rms is not None and p.sigma_dot_rms > 0):
        why = fs.reason if fres is None else "no recorded modulation"
        return PointPrediction(p.name, None, None, None, why, None, None, why)
    pred = theory.predict(fres.G, fres.sigma_D, p.sigma0, p.sigma_dot_rms)
    if pred.eta is None:
        eta, eta_se, eta_why = None, None, f"sigma0 >= fitted sigma_D = {fres.sigma_D:.4g} Pa: the model predicts flow"
    else:
        eta, eta_se, eta_why = pred.eta, pred.eta * dln_eta_pred(fres, p.sigma0, p.sigma_dot_rms), None
    if eta is not None and p.eta_dem is not None:
        ratio = p.eta_dem / eta
        ratio_se, ratio_why = ratio * math.hypot(p.eta_dem_stderr / p.eta_dem, eta_se / eta), None
    else:
        ratio, ratio_se, ratio_why = None, None, p.eta_dem_reason or eta_why
    eta_star = (p.eta_dem / math.sqrt(1 - (p.sigma0 / fres.sigma_D) ** 2)
                if p.eta_dem is not None and fres.sigma_D > p.sigma0 else None)
    return PointPrediction(p.name, pred, eta, eta_se, eta_why, ratio, ratio_se, ratio_why, eta_star)


def predict_points(points: tuple[ModulatedPoint, ...], fs: FitSummary) -> tuple[PointPrediction, ...]:
    """:func:`predict_point` for every point, in order."""
    return tuple(predict_point(p, fs) for p in points)


def predict_fit_free(point: ModulatedPoint, G: float | None, sigma_D: float | None) -> FitFreePoint:
    """The prediction for one run from a measured modulus and flow threshold (Pa), no fit; the drift in delta / G.

    ``eta_pred = G / f*`` (:func:`vane_dem.fluidity.theory.predict` with the
    run's recorded RMS stress rate), ``elastic_drift`` the run's strain per
    cycle over delta / G and ``elastic_drift_letter`` the letter's value of it
    (:func:`vane_dem.fluidity.theory.elastic_drift`), delta the recorded
    amplitude where there is one.
    """
    p = point
    delta = p.delta_recorded if p.delta_recorded else p.delta
    missing = ("no measured sigma_D" if sigma_D is None or not math.isfinite(sigma_D) else
               "no lock-in modulus" if G is None or not math.isfinite(G) or G <= 0 else
               "no recorded modulation" if not p.sigma_dot_rms or not delta else None)
    spc = p.drift.gamma_dot_inf / p.freq if p.drift is not None and p.freq > 0 else None
    drift = spc / (delta / G) if spc is not None and missing is None else None
    if missing is not None:
        return FitFreePoint(p.name, None, None, drift, None, None, missing)
    s = p.sigma0 / sigma_D
    if abs(s) >= 1:
        return FitFreePoint(p.name, None, None, drift, None, None,
                            f"sigma0 = {p.sigma0:.4g} Pa is not below the measured sigma_D = {sigma_D:.4g} Pa")
    pred = theory.predict(G, sigma_D, p.sigma0, p.sigma_dot_rms)
    ratio = p.eta_dem / pred.eta if p.eta_dem is not None and math.isfinite(p.eta_dem) else None
    return FitFreePoint(p.name, pred.eta, ratio, drift,
                        theory.elastic_drift(p.sigma0, sigma_D, p.sigma_dot_rms, delta, p.freq),
                        s / math.sqrt(1.0 - s * s), None if ratio is not None else "no eta_dem (no resolved drift)",
                        windows=tuple((w.start, w.end, w.strain_per_period / (delta / G)) for w in p.windows),
                        t_obs=sigma_D / delta)  # T_obs in periods (fluidity.theory.observation_periods)


def fit_fig3_lines(spec: StudySpec, points: tuple[ModulatedPoint, ...]) -> tuple[Fig3LineFit, ...]:
    """gamma_dot_inf = slope R_sigma + intercept per sigma0, weighted by 1/stderr^2 (two distinct R_sigma at least)."""
    lines = []
    for s0 in spec.sigma0:
        ps = [p for p in points if p.sigma0 == s0 and p.complete]
        if len(ps) < 2:
            continue
        x = np.array([p.R_sigma for p in ps])
        y = np.array([p.drift.gamma_dot_inf for p in ps])
        w = 1.0 / np.maximum(np.array([p.drift.stderr for p in ps]), 1e-300) ** 2
        if len(set(x.tolist())) < 2:
            continue
        A = np.column_stack([x, np.ones_like(x)])
        cov = np.linalg.pinv(A.T @ (A * w[:, None]))
        coef = cov @ (A.T @ (w * y))
        lines.append(Fig3LineFit(s0, float(coef[0]), float(math.sqrt(max(cov[0, 0], 0))), float(coef[1]),
                                 float(math.sqrt(max(cov[1, 1], 0)))))
    return tuple(lines)


def analyse(sc: Scene, spec: StudySpec, runs: list[RunSpec], run_dir: Path, info: dict[str, RunInfo], *,
            runs_wall_s: float = 0.0, flow_threshold: FlowThreshold | None = None,
            arrest_threshold: ArrestThreshold | None = None) -> StudyResults:
    """Read every complete record and run every stage: the study's results.

    Parameters
    ----------
    sc : Scene
        The study's scene.
    spec : StudySpec
    runs : list of RunSpec
        The plan.
    run_dir : Path
        Folder of the records (``<name>.h5``, and ``<name>.dump`` where grains were dumped).
    info : dict
        ``{name: RunInfo}`` from the execution (a failed run's error explains its point).
    runs_wall_s : float
        Wall time of preparing and running, s (reported as is).
    flow_threshold : FlowThreshold, optional
        The packing's measured sigma_D (its probes ran before): the fit-free
        predictions (:func:`predict_fit_free`) take it.
    arrest_threshold : ArrestThreshold, optional
        The packing's sigma_D_arrest, measured from flow: where it has a
        value, it is the threshold the letter's formula takes
        (:func:`vane_dem.measure.arrest.letter_threshold`), and the fit-free predictions take it instead.
    """
    recs = read_records(runs, run_dir)
    thr = measure_threshold(sc, spec, recs)
    creeps = measure_creep(spec, runs, recs)
    points = measure_points(sc, spec, runs, recs, info)
    sD_m = letter_threshold(flow_threshold, arrest_threshold)
    gi, gmax = measure_inphase(runs, recs)
    fixed = (fit_fluidity(sc, spec, runs, recs, thr, creeps, G_fixed=gmax.estimate, sigma_D_measured=sD_m)
             if gmax.estimate > 0 else None)
    # the free fit also starts where the fixed-G one ended: free, it can then not fit worse
    fs = fit_fluidity(sc, spec, runs, recs, thr, creeps, sigma_D_measured=sD_m, seed=fixed)
    use = fixed if fixed is not None and fixed.result is not None else fs
    return StudyResults(
        scene=sc, spec=spec, runs=tuple(runs), records=recs, run_info=dict(info), threshold=thr, creep=creeps,
        points=points, predictions=predict_points(points, use), fit=fs, fig3_lines=fit_fig3_lines(spec, points),
        rearrangements=events.measure_rearrangements(spec, runs, run_dir, recs, fs), runs_wall_s=runs_wall_s,
        inphase=gi, lockin_modulus=gmax, fit_fixed=fixed, profile=sigma_D_profile(fixed, spec) if fixed is not None else None,
        predictions_free=predict_points(points, fs), flow_threshold=flow_threshold, arrest_threshold=arrest_threshold,
        fit_free=() if sD_m is None else settling.with_model_windows(
            tuple(predict_fit_free(p, gmax.estimate, sD_m) for p in points), points, runs, creeps, spec,
            gmax.estimate, use.a.value if use is not None else None, sD_m))


