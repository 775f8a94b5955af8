"""The study's data products built from :class:`~vane_dem.study.per_replica.results.StudyResults`: summary.json and study.h5.

:func:`summary_json` builds the plain-data summary (``summary.json``, layout
``vane_dem_study_summary`` 1.0) and :func:`study_tree` the tree of
``study.h5`` (layout in :mod:`vane_dem.storage`).  Units are SI and named
next to the numbers.  JSON never holds NaN: an undetermined number is null,
and where a result says why, the reason sits next to it.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any, Mapping

import numpy as np

from ... import __version__, storage
from ...errors import RunError
from .. import schema
from ...measure.arrest import letter_threshold
from ..specify.plan import tag
from .tables import POINTS
from ..specify.spec import PERIOD_MEAN
from ..per_replica.results import (
    ratio_or_none,
    CreepHoldFit,
    FitFreePoint,
    FitSummary,
    ModulatedPoint,
    PointPrediction,
    Rearrangement,
    StudyResults,
    Value,
)

POINT_UNITS = {"sigma0": "Pa", "delta": "Pa", "freq": "Hz", "R_sigma": "Pa/s", "gamma_dot_inf": "1/s",
               "eta_dem": "Pa s", "eta_pred": "Pa s", "ratio": "1", "sigma_dot_rms": "Pa/s"}
#: units of the fit-free keys, added to a point's ``units`` where they are given
FIT_FREE_UNITS = {"eta_pred_measured": "Pa s", "ratio_measured": "1", "elastic_drift": "1",
                  "elastic_drift_letter": "1", "s_factor": "1"}
REARRANGEMENT_UNITS = {"times": "s", "rate": "1/(m^3 s)", "f": "1/s", "k": "m^3"}
FIT_METHOD = ("scipy least_squares (trf, x_scale='jac', analytic-structure Jacobian: central differences "
              "with the history sampled once per record and all initial fluidities of a record sharing one "
              "propagator) in (ln G, ln a, ln sigma_D, ln f0 per sigma0); r = a (G/sigma_D)^2; strain offset "
              "per record projected out; model driven by the applied stress (drive law on a grid 2x finer "
              "than the record, checked equal to the recorded sigma at the samples); the first fit_skip after "
              "the load (inertial ringing, outside the model) left out; several starts, lowest cost kept")
#: what the fit compares under ``study.fit_target = "period_mean"``
PERIOD_MEAN_METHOD = ("; fitted: the mean strain of each modulation period and of log-spaced bins (16 a decade) of "
                      "each hold, model (10 outputs a bin, stress nodes at its breakpoints only) against record "
                      "(every sample); starts on a grid of sigma_D and a (a = auto, 0.1, 0.3, 1, 3), each screened "
                      "for 15 evaluations, the lowest-cost one continued; sigma_D searched up to 10 threshold_sigma_max, "
                      "a and f0 within fixed ranges (at_bound names a parameter that ended on its bound); the free "
                      "fit also starts at the fixed-G optimum")


def finite_or_none(obj: Any) -> Any:
    """``obj`` as JSON data: every non-finite float becomes None, tuples become lists, numpy scalars Python ones."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, np.floating):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    return obj


def typed(cls: type[schema.ResultNode], **fields: Any) -> Any:
    """A node of the result tree from its fields, non-finite numbers as null (JSON has no NaN).

    A field left out is absent from the file (the tree writes set fields
    only), so a key that is there only sometimes is passed only then.
    """
    return cls(**finite_or_none(fields))


def _given(**fields: Any) -> dict[str, Any]:
    """The fields whose value is not None: the optional keys a node carries only when they say something."""
    return {k: v for k, v in fields.items() if v is not None}


def quantity(v: Value) -> schema.Quantity:
    """A number of one packing: value, stderr, units, then ``reason`` where undetermined and ``method`` where given."""
    return typed(schema.Quantity, value=v.value, stderr=v.stderr, units=v.units, **_given(reason=v.reason, method=v.method))


def _drift_fields(p: ModulatedPoint) -> dict[str, Any]:
    """The measured fields of a complete point."""
    de = p.drift
    known = (dict(eta_dem_stderr=p.eta_dem_stderr, eta_dem_ci=list(p.eta_dem_ci)) if de.resolved else
             dict(eta_dem_lower_bound=p.eta_dem_lower_bound, eta_dem_reason=p.eta_dem_reason))
    return dict(sigma_dot_rms=p.sigma_dot_rms, delta_recorded=p.delta_recorded, gamma_dot_inf=de.gamma_dot_inf,
                gamma_dot_inf_stderr=de.stderr, gamma_dot_inf_ci=list(de.ci), resolved=de.resolved, linear=de.linear,
                resolution=de.resolution, eta_dem=p.eta_dem, **known)


def _prediction_fields(q: PointPrediction) -> dict[str, Any]:
    """The model's prediction at a point (the predicting fit's), or why there is none."""
    pred = q.prediction
    return dict(eta_pred=q.eta_pred,
                **({"eta_pred_stderr": q.eta_pred_stderr} if q.eta_pred is not None else
                   {"eta_pred_reason": q.eta_pred_reason}),
                **({} if pred is None else {"gamma_dot_inf_pred": pred.gamma_dot_inf, "regime_pred": pred.regime}),
                ratio=q.ratio,
                **({"ratio_stderr": q.ratio_stderr} if q.ratio is not None else {"ratio_reason": q.ratio_reason}),
                **({} if pred is None else {"eta_star": q.eta_star}))


def _windows(windows) -> list[schema.DriftWindowNode]:
    return [schema.DriftWindowNode(start=a, end=b, elastic_drift=finite_or_none(x)) for a, b, x in windows]


def _fit_free_fields(ff: FitFreePoint) -> dict[str, Any]:
    """A point's prediction without a fit (the measured G and sigma_D) and the drift's time course."""
    return dict(eta_pred_measured=ff.eta_pred, ratio_measured=ff.ratio, elastic_drift=ff.elastic_drift,
                elastic_drift_letter=ff.elastic_drift_letter, s_factor=ff.s_factor, **_given(fit_free_reason=ff.reason),
                **({"drift_windows": _windows(ff.windows), "T_obs_periods": ff.t_obs} if ff.windows else {}),
                **({"model_windows": _windows(ff.model_windows)} if ff.model_windows else {}))


def replica_point(p: ModulatedPoint, q: PointPrediction, q_free: PointPrediction | None = None,
                  ff: FitFreePoint | None = None) -> schema.ReplicaPoint:
    """One modulated point of summary.json: what was measured, what the model predicts, the units."""
    if p.complete:
        base = p.creep_baseline
        measured = _drift_fields(p)
        after = dict(creep_baseline=None if base is None else typed(
            schema.CreepRate, gamma_dot=base.gamma_dot_inf, ci=list(base.ci), held_to=p.baseline_held_to),
            note=p.drift.note, drift=p.drift.as_dict())
    else:
        measured = dict(gamma_dot_inf=None, gamma_dot_inf_ci=None, eta_dem=None)
        after = dict(reason=p.reason)
    return typed(
        schema.ReplicaPoint, name=p.name, sigma0=p.sigma0, delta=p.delta, freq=p.freq, waveform=p.waveform,
        R_sigma=p.R_sigma, status=p.status, **measured, **_prediction_fields(q),
        # the free fit's prediction beside the fixed-G fit's
        **({} if q_free is None else {"eta_pred_free": q_free.eta_pred, "ratio_free": q_free.ratio}),
        **({} if ff is None else _fit_free_fields(ff)),
        **({} if p.avalanches is None else {"avalanches": schema.AvalancheCount(count=p.avalanches.count,
                                                                               periods=p.avalanches.periods)}),
        **after, units=dict(POINT_UNITS, **(FIT_FREE_UNITS if ff is not None else {})))


def creep_hold(c: CreepHoldFit) -> schema.CreepHold:
    return typed(schema.CreepHold, name=c.name, sigma0=c.sigma0, log_creep=c.log_creep.as_dict(), gamma_end=c.gamma_end,
                 gamma_at_modulation_start=c.gamma_at_modulation_start)


def free_fit(fs: FitSummary) -> schema.FreeFit | None:
    """The fit block of summary.json (None without a fit)."""
    f = fs.result
    if f is None:
        return None
    return typed(
        schema.FreeFit, method=FIT_METHOD + (PERIOD_MEAN_METHOD if fs.target == PERIOD_MEAN else ""),
        success=f.success, converged=f.success, message=f.message, nfev=f.nfev, njev=f.njev, wall_s=f.wall_s,
        n_starts=f.n_starts, nfev_all_starts=f.nfev_all_starts, wall_s_all_starts=f.wall_s_all_starts,
        analysis_fit_wall_s=fs.wall_s, n_samples=f.n_samples, dof=f.dof, chi2_red=f.chi2_red,
        stderr_inflation=f.inflation, residual_lag1_correlation=f.rho_lag1, f0=f.f0, f0_groups=f.f0_groups,
        rms_residual=f.rms_residual, noise_scale=f.noise_scale, start=asdict(fs.start), cov_log=f.cov_log.tolist(),
        corr_ln_G_a_r=np.asarray(f.corr_G_a_r).tolist(), corr_ln_G_a_sigmaD=np.asarray(f.corr_G_a_sigmaD).tolist(),
        cond_corr=f.cond_corr, local_minima=[m.as_dict() for m in f.local_minima], uncertainty=f.uncertainty,
        target=fs.target, criterion=fs.criterion, at_bound=list(f.at_bound))


def _over_runs(x) -> schema.RunsInterval | None:
    """A modulus of one packing over its runs (Pa), or None."""
    return None if x is None else typed(schema.RunsInterval, value=x.estimate, ci=[x.lo, x.hi], level=x.level,
                                        n_runs=x.n, units="Pa", method=x.method)


def _sigma_D_profile(pr) -> schema.SigmaDProfile:
    return typed(schema.SigmaDProfile, G=pr.G, sigma_D=list(pr.sigma_D), cost=list(pr.cost), delta_cost=pr.delta_cost,
                 ci=list(pr.ci), level=0.95, units={"G": "Pa", "sigma_D": "Pa", "cost": "1"},
                 method="cost minimised over a and f0 at each sigma_D, G fixed; interval where "
                        "it stays within 1.92 chi2_red inflation^2 of the minimum")


def fixed_fit_fields(res: StudyResults) -> dict[str, Any]:
    """``G_inphase``, ``G_lockin``, ``fit_fixed_G`` (with ``sigma_D_profile``), ``fit_comparison`` of summary.json."""
    moduli = dict(G_inphase=_over_runs(res.inphase), G_lockin=_over_runs(res.lockin_modulus))
    ff = res.fit_fixed
    if ff is None or ff.result is None:
        return dict(**moduli, fit_fixed_G=None, fit_fixed_G_reason="no in-phase modulus" if ff is None else ff.reason)
    f, free = ff.result, res.fit.result
    fixed = typed(
        schema.FixedFit, **{k: quantity(getattr(ff, k)) for k in ("G", "a", "r", "sigma_D")},
        fixed=list(f.fixed), chi2_red=f.chi2_red, cost=f.cost, dof=f.dof, success=f.success, n_starts=f.n_starts,
        uncertainty=f.uncertainty, start=asdict(ff.start), local_minima=[m.as_dict() for m in f.local_minima],
        analysis_fit_wall_s=ff.wall_s, note="G held at G_lockin; standard errors given G (its own interval is not "
                                            "propagated)",
        target=ff.target, criterion=ff.criterion, message=f.message, nfev=f.nfev, nfev_all_starts=f.nfev_all_starts,
        at_bound=list(f.at_bound), **({} if res.profile is None else {"sigma_D_profile": _sigma_D_profile(res.profile)}))
    etas = [ratio_or_none(q.eta_pred, qf.eta_pred) for q, qf in zip(res.predictions, res.predictions_free)]
    etas = [x for x in etas if x is not None]
    comparison = None if free is None else typed(
        schema.FitComparison, G_free_over_G_lockin=res.free_over_fixed("G"),
        sigma_D_free_over_fixed=res.free_over_fixed("sigma_D"), a_free_over_fixed=res.free_over_fixed("a"),
        chi2_red_free=free.chi2_red, chi2_red_fixed=f.chi2_red,
        eta_pred_free_over_fixed_median=float(np.median(etas)) if etas else None, eta_pred_from="fit_fixed_G")
    return dict(**moduli, fit_fixed_G=fixed, fit_comparison=comparison)


def rearrangement_run(e: Rearrangement) -> schema.RearrangementRun:
    """One run's rearrangements: the analysis, the rate, the fitted f(t) and their correlation."""
    head = dict(name=e.name, role=e.role, sigma0=e.sigma0, delta=e.delta, freq=e.freq, dump=e.dump,
                units=dict(REARRANGEMENT_UNITS), status=e.status, threshold=e.threshold)
    if e.status != "complete":
        return typed(schema.RearrangementRun, **head, reason=e.reason)
    fluidity = {} if e.fluidity is None else {"fluidity": typed(
        schema.RunFluidity, times=np.asarray(e.fluidity.t).tolist(), f=np.asarray(e.fluidity.f).tolist(), f0=e.f0,
        blowup_time=e.fluidity.blowup_time)}
    return typed(schema.RearrangementRun, **head, analysis=e.analysis, times=np.asarray(e.results.times).tolist(),
                 rate=np.asarray(e.results.rate).tolist(), **fluidity,
                 correlation=None if e.correlation is None else e.correlation.as_dict(),
                 **_given(correlation_reason=e.correlation_reason), maps_figure=e.maps_figure)


def packing_id(records: Mapping[str, storage.Record]) -> schema.PackingId | None:
    """The grains every one of a replica's records ran on: key and sha256 (None for non-DEM records).

    Raises
    ------
    RunError
        The records ran on different grains: a replica never mixes packings
        (the study reruns a record of other grains before it gets here), so
        this is a fault to report, not a result to write.
    """
    seen = {(pk.get("key"), pk.get("data_sha256")) for rec in records.values()
            if isinstance(pk := rec.meta.get("packing"), dict) and pk.get("key")}
    if not seen:
        return None
    if len(seen) > 1:
        names = ", ".join(sorted(f"{k}/{(h or '?')[:12]}" for k, h in seen))
        raise RunError(f"the records of one replica ran on {len(seen)} packings ({names}); run the study again")
    key, sha = seen.pop()
    return schema.PackingId(key=key, sha256=sha)


def arrest_fields(res: StudyResults) -> dict[str, Any]:
    """``sigma_D_arrest``, its hysteresis against the from-rest threshold and the threshold the letter took."""
    rest, arrest = res.flow_threshold, res.arrest_threshold
    letter = letter_threshold(rest, arrest)
    if arrest is None:
        return _given(sigma_D_letter=letter)
    ratio = (arrest.value / rest.value if rest is not None and math.isfinite(rest.value)
             and math.isfinite(arrest.value) else None)
    return dict(sigma_D_arrest=arrest.as_dict(), threshold_hysteresis=ratio, sigma_D_letter=letter)


def summary_json(res: StudyResults) -> schema.ReplicaSummary:
    """One packing's summary (its summary.json), built node by node of its typed tree."""
    fs = res.fit
    packing = packing_id(res.records)
    return typed(
        schema.ReplicaSummary, layout=schema.LAYOUT, layout_version=schema.LAYOUT_VERSION, kind="replica",
        vane_dem=__version__, scene=res.scene.name, units_system="SI",
        sigma_Y=quantity(res.threshold.sigma_Y), sigma_D=quantity(fs.sigma_D), G=quantity(fs.G), a=quantity(fs.a),
        r=quantity(fs.r), sigma_D_measured=None if res.flow_threshold is None else res.flow_threshold.as_dict(),
        **arrest_fields(res), **({} if packing is None else {"packing": packing}),
        points=[replica_point(p, q, qf, ff) for (p, q), qf, ff in zip(
            res.compared(), res.predictions_free or (None,) * len(res.points), res.fit_free or (None,) * len(res.points))],
        creep=[creep_hold(c) for c in res.creep],
        fig3_lines={tag(ln.sigma0): typed(schema.Fig3Line, sigma0=ln.sigma0, slope=ln.slope, slope_stderr=ln.slope_stderr,
                                          intercept=ln.intercept, intercept_stderr=ln.intercept_stderr,
                                          units={"slope": "1/Pa", "intercept": "1/s"}) for ln in res.fig3_lines},
        fit=free_fit(fs), fit_error=fs.error, **fixed_fit_fields(res), study=res.spec.as_dict(),
        runs={k: typed(schema.RunOutcome, reused=v.reused, ok=v.ok, wall_s=v.wall_s, error=v.error)
              for k, v in res.run_info.items()},
        timing=typed(schema.Timing, runs_wall_s=res.runs_wall_s),
        rearrangements=[rearrangement_run(e) for e in res.rearrangements],
        unresolved_points=sum(1 for p in res.points if p.complete and not p.drift.resolved))


def _points_node(summary: schema.ReplicaSummary) -> dict:
    """/analysis/points: the columns of points.csv (:data:`~vane_dem.study.products.tables.POINTS`), and why a ratio is null."""
    node = POINTS.node(summary)
    node["@attrs"]["null_reason"] = {p.name: p.ratio_reason for p in summary.points if p.ratio is None}
    return node


def _fit_node(fs: FitSummary) -> dict:
    f = fs.result
    node: dict[str, Any] = {"@attrs": {"G": f.G, "a": f.a, "r": f.r, "sigma_D": f.sigma_D,
                                       **{f"{k}_stderr": v for k, v in f.stderr.items()},
                                       "units": {"G": "Pa", "a": "1", "r": "1", "sigma_D": "Pa"},
                                       "f0": f.f0, "success": int(f.success), "message": f.message}}
    node["cov_log"] = (f.cov_log, "1")
    node["curves"] = {name: {"time": (t, "s"), "gamma_model": (gm, "1")} for name, (t, gm) in fs.curves.items()}
    return node


def study_tree(res: StudyResults, summary: schema.ReplicaSummary | None = None) -> dict:
    """The tree of one packing's study.h5: spec, summary, every run's record, the points and the fit."""
    summary = summary if summary is not None else summary_json(res)
    tree: dict[str, Any] = {"spec": {"@attrs": {"scene": res.scene.to_dict(), "study": res.spec.as_dict()}},
                            "summary": {"@attrs": {"json": storage.to_json(summary.as_json(), indent=None)}}}
    runs: dict[str, Any] = {}
    for r in res.runs:
        rec = res.records.get(r.name)
        node: dict[str, Any] = {"@attrs": {"role": r.role, "sigma0": r.sigma0, "delta": r.delta, "freq": r.freq,
                                           "status": rec.status if rec else "missing or incomplete"}}
        if rec is not None:
            node["timeseries"] = {k: (v, rec.units[k]) for k, v in rec.timeseries.items()}
            node["meta"] = {"@attrs": rec.meta}
        runs[r.name] = node
    tree["runs"] = runs
    tree["analysis"] = {"points": _points_node(summary)}
    if res.fit.result is not None:
        tree["fit"] = _fit_node(res.fit)
    return tree

