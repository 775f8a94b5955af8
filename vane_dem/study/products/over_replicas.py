"""The top-level products of a study: summary.json, study.h5, points.csv, report.md, from one :class:`Aggregate`.

``summary.json`` keeps every key of a single-packing summary, at replica
level (``sigma_Y``, ``G``, ``a``, ``r``, ``sigma_D`` are medians over
replicas with an interval from their scatter; each point's
``gamma_dot_inf``, ``eta_dem``, ``eta_pred`` and ``ratio`` are medians over
its drifting replicas) and adds ``replicas``, ``G_inphase``, ``verdict`` and,
per point, ``n_replicas``, ``fraction_drifting`` (with ``_ci``),
``strain_per_cycle`` (with ``_ci``), ``eta_dem_ci``, and the run length:
``periods`` (median over replicas, with ``periods_range``) against the
theory's ``T_obs_periods`` = sigma_D / delta (median over replicas).  Each replica's own
products are in ``replicas/rNN/``.  The summary is a
:class:`~vane_dem.study.schema.StudySummary`; ``study.h5`` holds it, the
points over replicas as columns and an external link to each replica's own
``study.h5``; ``points.csv`` the same columns.  The report's tables and the
points' file columns are those of
:data:`vane_dem.study.products.tables.REPLICA_TABLES`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ... import __version__, provenance, storage
from ..over_replicas import cost
from ..judging import judge
from .. import schema
from ...measure import replicas as rp
from ...fluidity import theory
from ..over_replicas.aggregate import Aggregate
from ..judging.verdict import drift_settled
from ..per_replica.results import RunInfo
from .summary import finite_or_none, typed
from ..over_replicas.reducers import PointStats
from .cells import cell as _cell, ci as _ci
from .figure_inputs import figure_inputs
from .tables import COST, REPLICA_LIST, STUDY_POINTS, VERDICT

if TYPE_CHECKING:
    from .figure_index import FigureProduct

UNITS = {"sigma_Y": "Pa", "G": "Pa", "a": "1", "r": "1", "sigma_D": "Pa", "G_inphase": "Pa"}


def interval(iv: rp.Interval, units: str, method: str | None = None) -> schema.Interval:
    """A replica-level value: estimate, interval, units, how many replicas, and how (and why, where undetermined)."""
    why = {} if iv.finite else {"reason": iv.method or "not determined"}
    return typed(schema.Interval, value=iv.estimate, ci=[iv.lo, iv.hi], level=iv.level, n_replicas=iv.n, units=units,
                 method=method or iv.method, **why)


def verdict(agg: Aggregate) -> dict[str, schema.VerdictClaim]:
    """``summary.json`` ``verdict``: one claim each (estimate, ci, expected, status, n_runs, why)."""
    return {c.name: typed(schema.VerdictClaim, estimate=c.estimate, ci=list(c.ci), expected=c.expected, status=c.status,
                          n_runs=c.n_runs, why=c.why) for c in agg.claims}


#: the units of a point's fields over replicas (``points[*].units``)
POINT_UNITS = {"sigma0": "Pa", "delta": "Pa", "freq": "Hz", "R_sigma": "Pa/s", "gamma_dot_inf": "1/s",
               "strain_per_cycle": "1", "eta_dem": "Pa s", "eta_pred": "Pa s", "ratio": "1",
               "periods": "1", "T_obs_periods": "1", "runs.gamma_dot_inf": "1/s", "runs.excess": "1/s",
               "runs.sigma0": "Pa", "runs.delta": "Pa", "runs.R_sigma": "Pa/s", "runs.eta_pred": "Pa s",
               "runs.eta_pred_measured": "Pa s", "runs.elastic_drift": "1", "runs.elastic_drift_letter": "1",
               "runs.s_factor": "1",
               "elastic_drift": "1", "elastic_drift_letter": "1", "eta_pred_measured": "Pa s",
               "ratio_measured": "1", "core_seconds": "s", "core_seconds_parts": "s"}


def study_point(agg: Aggregate, ps: PointStats, pc: cost.PointCost | None = None) -> schema.StudyPoint:
    """One point over replicas: the single-packing keys at replica level, the replica statistics, its cost (``pc``).

    Every number over replicas is a field of ``ps``, reduced as
    :data:`vane_dem.study.over_replicas.reducers.POINT_FIELDS` declares; here it is only laid out.
    """
    runs = [r for r in agg.runs if (r.level, r.delta_key, r.freq) == (ps.level, ps.delta_key, ps.freq)]
    drifting = ps.n_drifting > 0
    gm = ps.strain_per_cycle_gmean
    ci = {f"{name}_ci": [getattr(ps, name).lo, getattr(ps, name).hi]
          for name in ("fraction_drifting", "strain_per_cycle", "strain_per_cycle_gmean", "eta_dem", "elastic_drift",
                       "elastic_drift_letter", "eta_pred_measured")}
    windows = {} if not ps.drift_windows else {"drift_windows": [
        typed(schema.WindowOverReplicas, start=a, end=b, n_replicas=n, elastic_drift=iv.estimate, ci=[iv.lo, iv.hi])
        for a, b, n, iv in ps.drift_windows]}
    slips = {} if ps.avalanches is None else {"avalanches": typed(
        schema.AvalanchesOverRuns, count=ps.avalanches[0], periods=ps.avalanches[1],
        per_100=100.0 * ps.avalanches[0] / ps.avalanches[1] if ps.avalanches[1] else None)}
    if pc is None:
        costed = {"core_seconds": None, "core_seconds_reason": "not costed"}
    else:
        costed = {"core_seconds": pc.core_s, "core_seconds_parts": dict(pc.parts),
                  **({} if pc.reason is None else {"core_seconds_reason": pc.reason})}
    return typed(
        schema.StudyPoint,
        name=f"level{ps.level:g}_delta{ps.delta_key:g}_f{ps.freq:g}", sigma0_level=ps.level, sigma0=ps.sigma0,
        delta_level=ps.delta_key, delta=ps.delta, freq=ps.freq,
        R_sigma=theory.r_sigma(ps.delta, ps.freq) if ps.delta else None, status="complete" if drifting else "no drift",
        n_replicas=ps.n_replicas, states=schema.PointStates(**ps.states),
        fraction_drifting=ps.fraction_drifting.estimate, gamma_dot_inf=ps.gamma_dot_inf,
        strain_per_cycle=ps.strain_per_cycle.estimate, strain_per_cycle_gmean=gm.estimate,
        drifting_replicas_needed=ps.drifting_replicas_needed,
        eta_dem=ps.eta_dem.estimate if drifting else None, eta_dem_gmean=ps.eta_dem_gmean.estimate,
        eta_pred=ps.eta_pred, ratio=ps.ratio if drifting else None,
        periods=ps.periods, periods_range=ps.periods_range, T_obs_periods=ps.T_obs_periods, **windows, **slips,
        elastic_drift=ps.elastic_drift.estimate, elastic_drift_letter=ps.elastic_drift_letter.estimate,
        eta_pred_measured=ps.eta_pred_measured.estimate, ratio_measured=ps.ratio_measured if drifting else None,
        decided_replicas=ps.n_replicas - ps.states.get("undecided", 0),
        decided=judge.point_decided(ps.states, ps.n_replicas, finite_or_none(float(gm.estimate)),
                                    finite_or_none([float(gm.lo), float(gm.hi)]), agg.spec.target_ci),
        **costed, **ci,
        # every run's own state, so that a reader can pair runs across studies on the same packings
        runs=[typed(schema.PointRun, replica=r.replica, state=r.state.state, why=r.state.why,
                    gamma_dot_inf=float(r.gamma_dot_inf),
                    excess=[float(r.state.excess.estimate), float(r.state.excess.lo), float(r.state.excess.hi)],
                    sigma0=r.sigma0, delta=r.delta, R_sigma=r.R_sigma, eta_pred=r.eta_pred,
                    eta_pred_measured=r.eta_pred_measured, elastic_drift=r.elastic_drift,
                    elastic_drift_letter=r.elastic_drift_letter, s_factor=r.s_factor)
              for r in runs],
        units=dict(POINT_UNITS), **({} if drifting else {"reason": ps.reason}))


def replicas_for_target(points: Sequence[schema.StudyPoint], target: float) -> schema.ReplicasForTarget:
    """The replicas a study would need for every drifting point's strain per cycle to reach +-``target``.

    Per point, the drifting replicas its geometric mean's interval needs at
    the scatter seen (``drifting_replicas_needed``), divided by the share of
    its replicas that drift (one that arrests, or is still undecided at the
    period cap, adds nothing to it); the study's need is the largest over its
    points.  A plan from a pilot's scatter, not a measurement: points with
    fewer than three drifting replicas give none.
    """
    need = {}
    for p in points:
        n, drifting = p.drifting_replicas_needed, p.states.drifting
        if n is not None and drifting:
            need[p.name] = math.ceil(n * p.n_replicas / drifting)
    worst = max(need, key=need.get) if need else None
    return typed(
        schema.ReplicasForTarget, target=target, replicas=need.get(worst), point=worst, per_point=need,
        method="geometric mean's t interval of the drifting replicas' strain per cycle, at their present "
               "log-scatter, over the share of the point's replicas that drift; largest over the points")


def replicated_summary(sc, agg: Aggregate, info: dict[str, RunInfo], wall_s: float, *,
                       costs: list[cost.ReplicaCost] | None = None,
                       timing: dict[str, Any] | None = None) -> schema.StudySummary:
    """The top-level summary.json of a study over replicas, built node by node of its typed tree.

    ``wall_s`` is the wall time until the analysis started (s); ``costs``
    every replica's records costed (:func:`vane_dem.study.over_replicas.cost.replica_cost`;
    None: no point is costed); ``timing`` the rest of ``timing``
    (``wall_s``, ``analysis_wall_s``, ``workers``).
    """
    reps = [typed(schema.ReplicaEntry, index=o.index, seed=o.seed, folder=f"replicas/r{o.index:02d}",
                  sigma_Y=None if o.results is None else o.results.threshold.sigma_Y.value,
                  sigma_D_measured=None if o.results is None or o.results.flow_threshold is None
                  else o.results.flow_threshold.value,
                  **_arrest_entry(o), G_inphase=o.G_inphase, reason=o.reason) for o in agg.replicas]
    pcs = cost.point_costs(costs) if costs is not None else {}
    points = [study_point(agg, ps, pcs.get((ps.level, ps.delta_key, ps.freq)) if costs is not None else None)
              for ps in agg.points]
    return typed(
        schema.StudySummary, layout=schema.LAYOUT, layout_version=schema.LAYOUT_VERSION, kind="study", vane_dem=__version__,
        scene=sc.name, units_system="SI", replicas=len(agg.replicas), replica_list=reps,
        **{k: interval(getattr(agg, k), UNITS[k]) for k in ("sigma_Y", "sigma_D", "G", "a", "r")},
        sigma_D_measured=interval(agg.sigma_D_measured, "Pa", "each replica's flow threshold by bisection on "
                                                              "holds (no fit), median over replicas"),
        **_arrest_over_replicas(agg), **_settling(agg),
        G_inphase=interval(agg.G_inphase, "Pa", "lock-in G' at the modulation frequency, median over each "
                                                "replica's runs, then over replicas"),
        fit_fixed_G=schema.FixedFitOverReplicas(
            a=interval(agg.fixed_a, "1"), sigma_D=interval(agg.fixed_sigma_D, "Pa"),
            method="each replica's fit with G fixed to its own lock-in modulus |G*|^2/G' "
                   "(eta_pred comes from it); medians over replicas"),
        fit_comparison=schema.FitComparisonOverReplicas(
            G_free_over_G_lockin=interval(agg.G_free_over_lockin, "1"),
            sigma_D_free_over_fixed=interval(agg.sigma_D_free_over_fixed, "1"), eta_pred_from="fit_fixed_G"),
        verdict=verdict(agg), points=points,
        replicas_for_target=replicas_for_target(points, agg.spec.target_ci),
        creep=[], fig3_lines={}, fit=None,
        fit_error="one fit per replica: see replicas/rNN/summary.json (medians above)",
        study=agg.spec.as_dict(),
        runs={k: typed(schema.RunOutcome, reused=v.reused, ok=v.ok, wall_s=v.wall_s, error=v.error)
              for k, v in info.items()},
        timing=_timing(wall_s, costs, timing), rearrangements=[],
        unresolved_points=sum(1 for p in points if p.status != "complete"),
        provenance=provenance.collect(scene=sc))


def _timing(runs_wall_s: float, costs: list[cost.ReplicaCost] | None, timing: dict | None) -> schema.Timing:
    """``timing``: wall times of the invocation (s) and, where costed, every record's and packing's core-s."""
    core = {}
    if costs is not None:
        runs = [c.runs_core_s for c in costs]
        packs = [c.packing_core_s for c in costs]
        core = {"runs_core_s": None if any(v is None for v in runs) else float(sum(runs)),
                "packings_core_s": None if any(v is None for v in packs) else float(sum(packs))}
    return typed(schema.Timing, runs_wall_s=runs_wall_s, **(timing or {}), **core)


def _plural(n: int, word: str) -> str:
    """``1 replica``, ``2 replicas``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def no_interval_note(summary: schema.StudySummary) -> str | None:
    """Why the study's values have no interval over replicas, said once (``2 replicas: no interval``), or None."""
    n = summary.replicas
    if n >= 3:
        return None
    return f"{_plural(n, 'replica')}: no interval (one over replicas needs 3; the fraction drifting has one over runs)"


def _quantity(q: schema.Interval | None, units: str = "") -> str:
    """``23.2 Pa [18.9, 30.6]``; ``18.9 Pa`` without an interval; ``none (reason)`` where undetermined."""
    if q is None or q.value is None:
        return f"none ({(q.reason if q is not None else None) or 'not measured'})"
    u = f" {units}" if units and units != "1" else ""
    return f"{_cell(q.value)}{u}{_ci(q.ci)}"


def headline(summary: schema.StudySummary) -> list[str]:
    """The study's fit-free headline, plain text, one result a line: what every output leads with.

    sigma_D measured (the threshold the verdict's ``eta_ratio`` uses), the
    lock-in G', sigma_Y, ``eta_ratio`` with its interval and status, as
    ``summary.json`` holds them; the fit's values are not among them (the
    verdict's ``eta_ratio_fit`` is the fit's).
    """
    v = summary.verdict.get("eta_ratio")
    ratio = ("none" if v is None or v.estimate is None else f"{_cell(v.estimate)}{_ci(v.ci)}") + \
        f": {'not judged' if v is None else v.status}"
    if summary.study.sigma_D_probes == 0:
        measured = "not measured (study.sigma_D_probes = 0: no fit-free eta_ratio)"
    else:
        measured = _quantity(summary.sigma_D_measured, "Pa")
    arrest = summary.sigma_D_arrest
    if arrest is not None:  # the letter's dynamical threshold was measured: the verdict takes it
        L = [f"sigma_D_arrest (drops from flow, no fit; the threshold of the verdict) = {_quantity(arrest, 'Pa')}",
             f"sigma_D measured from rest (holds, no fit) = {measured}; "
             f"hysteresis arrest / rest = {_quantity(summary.threshold_hysteresis, '')}".rstrip()]
    else:
        L = [f"sigma_D measured (holds, no fit; the threshold of the verdict) = {measured}"]
    L += [
         f"lock-in G' = {_quantity(summary.G_inphase, 'Pa')}, sigma_Y (ramp) = {_quantity(summary.sigma_Y, 'Pa')}",
         f"eta_ratio = eta_DEM / eta_pred (fit-free) = {ratio}"]
    note = no_interval_note(summary)
    return L + ([note] if note else [])


def verdict_text(verdict: Mapping[str, schema.VerdictClaim]) -> list[str]:
    """The verdict as a plain-text table: claim, estimate, interval, status (``why`` is in report.md)."""
    rows = [(name, _cell(c.estimate), _ci(c.ci).strip() or "-", c.status) for name, c in verdict.items()]
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(("claim", "estimate", "95 % CI", "status"))]
    head = ("claim", "estimate", "95 % CI", "status")
    return ["  ".join(x.ljust(w[i]) for i, x in enumerate(r)).rstrip() for r in (head, *rows)]


def verdict_markdown(verdict: Mapping[str, schema.VerdictClaim]) -> list[str]:
    """The verdict table a report opens with (:data:`~vane_dem.study.products.tables.VERDICT`)."""
    return ["## Verdict", "", *VERDICT.markdown(verdict), ""]


def _fit_comparison_lines(summary: schema.StudySummary) -> list[str]:
    """The fit's values, labelled as the fit's: a cross-check of the fit-free headline, not the result."""
    fx, cmp_ = summary.fit_fixed_G, summary.fit_comparison
    return ["**The fit (a cross-check, not the headline).** Each replica's fluidity fit with G fixed to its own "
            "lock-in modulus |G*|²/G' (= G' when G'' << G'; a, sigma_D and the initial fluidities fitted) gives "
            f"the fit's sigma_D = {_quantity(fx.sigma_D, 'Pa')}, a = {_quantity(fx.a)}; the verdict's "
            "`eta_ratio_fit` and the points' eta_pred of the fit come from it.  The free fit differs: G_free / G_lockin "
            f"= {_quantity(cmp_.G_free_over_G_lockin)}, sigma_D free / fixed = "
            f"{_quantity(cmp_.sigma_D_free_over_fixed)} (medians over replicas; each replica's report has its "
            "cost profile in sigma_D)."]


def _replicas_line(need: schema.ReplicasForTarget, have: int) -> str:
    """One sentence: how many replicas every drifting point's +-target interval would take."""
    pct = f"+-{need.target:.0%}"
    if need.replicas is None:
        return (f"Replicas for a {pct} strain per cycle: no estimate (no point has three drifting replicas to take "
                "a scatter from).")
    return (f"Replicas for a {pct} strain per cycle at every drifting point (geometric mean's interval, at the "
            f"scatter seen, over the share of each point's replicas that drift): about {need.replicas} (point "
            f"`{need.point}`; this study has {have}).  A plan from this study's scatter, itself uncertain.")


def _measured(summary: schema.StudySummary) -> str:
    """How sigma_D was measured without a fit, and which replicas gave only a bound."""
    m = summary.sigma_D_measured
    if m is None or m.n_replicas == 0:
        return "sigma_D measured: none (`study.sigma_D_probes` = 0)."
    bound = sum(r.sigma_D_measured is None and r.reason is None for r in summary.replica_list)
    note = f"; {_plural(bound, 'more replica')} gave only a bound (their reports say which)" if bound else ""
    arrest = ""
    if summary.sigma_D_arrest is not None:
        arrest = (f"  sigma_D_arrest is each replica's load at which its flow stops (drops from a flowing state, no "
                  f"fit; docs/thresholds.md), {_quantity(summary.sigma_D_arrest, 'Pa')}: the letter's dynamical "
                  f"threshold, which the fit-free eta_pred (with the lock-in modulus and each run's recorded stress "
                  f"rate) and the levels take; its ratio to the from-rest threshold "
                  f"is {_quantity(summary.threshold_hysteresis, '')} and the last flow history's over the first's "
                  f"{_quantity(summary.arrest_history_ratio, '')} (over "
                  f"{_plural(summary.arrest_history_ratio.n_replicas, 'replica')}).")
    takes = ("" if arrest else "; eta_pred without a fit (`eta_pred_measured`) takes it with the lock-in modulus and "
                               "each run's recorded stress rate")
    return (f"sigma_D measured is each replica's constant load above which a hold stops arresting (bisection on "
            f"holds, no fit), the median over {_plural(m.n_replicas, 'replica')}{note}{takes}.  Per "
            "point, `elastic_drift` (strain per cycle over delta / G) against the letter's value of it is in "
            "summary.json and `fig_elastic_drift`." + arrest)


def replicated_report(summary: schema.StudySummary, *, figures: Sequence[FigureProduct] = ()) -> str:
    """report.md of a study over replicas: the fit-free headline and the verdict first, then the points, the replicas.

    Read from the result tree (the summary as :func:`replicated_summary` builds it and ``read_study`` reads it
    back); ``figures``: the figures over replicas that were drawn, shown with their captions.
    """
    L = [f"# vane_dem study over {_plural(summary.replicas, 'replica')}: scene `{summary.scene}`", "",
         "## Headline (fit-free)", "", *(f"- {line}" for line in headline(summary)), ""]
    L += verdict_markdown(summary.verdict)
    L += [_measured(summary), "", *_fit_comparison_lines(summary), "",
          "## Points over replicas", "", *STUDY_POINTS.markdown(summary)]
    L += ["", _replicas_line(summary.replicas_for_target, summary.replicas)]
    for f in figures:
        L += ["", *f.markdown()[:-1]]
    L += ["", *cost_markdown(summary)]
    # sigma_D measured beside sigma_Y, replica by replica: the model's threshold against the ramp's
    L += ["", "## Replicas", "", *REPLICA_LIST.markdown(summary)]
    return "\n".join(L) + "\n"


def _median_worst(points: list[schema.StudyPoint]) -> str:
    """``median X core-s, worst Y core-s (`name`)`` over points that all have a cost."""
    worst = max(points, key=lambda p: p.core_seconds)
    med = float(np.median([p.core_seconds for p in points]))
    return f"median {med:.4g} core-s, worst {worst.core_seconds:.4g} core-s (`{worst.name}`)"


def cost_markdown(summary: schema.StudySummary) -> list[str]:
    """The report's cost section: first the median and worst core-seconds per decided point, then every point."""
    pts = summary.points
    decided = [p for p in pts if p.decided and p.core_seconds is not None]
    L = ["## What each point cost", ""]
    if decided:
        L.append(f"Core-seconds per decided point: {_median_worst(decided)}; {len(decided)} of {len(pts)} points "
                 f"decided (every replica drifting, arrested or flowing, the drift's geometric mean within "
                 f"+-{summary.study.target_ci:.0%}).")
    else:
        n = sum(bool(p.decided) for p in pts)
        L.append(f"Core-seconds per decided point: none to give ({n} of {len(pts)} points decided"
                 + (", without wall times in their records" if n else "") + ").")
    # every replica decided but the replicas' scatter wider than target_ci: more replicas, not longer runs, would
    # decide such a point, and what its runs cost is already known
    every = [p for p in pts if p.decided_replicas == p.n_replicas and p.core_seconds is not None]
    if every:
        L.append(f"Core-seconds per point decided on every replica (the drift's interval aside): "
                 f"{_median_worst(every)}; {len(every)} of {len(pts)} points.")
    L += ["", *COST.markdown(summary)]
    tm = summary.timing
    n = tm.workers
    on = "a Dask cluster's workers" if n is None else f"{n} local worker{'' if n == 1 else 's'}"
    L += ["", f"The invocation: {_cell(tm.wall_s, '.4g')} s of wall time ({_cell(tm.runs_wall_s, '.4g')} s "
          f"until the analysis, {_cell(tm.analysis_wall_s, '.4g')} s of analysis) on "
          f"{on}; its records cost {_cell(tm.runs_core_s, '.4g')} "
          f"core-s and its packings {_cell(tm.packings_core_s, '.4g')} core-s (reused records count what they "
          "cost when they ran)."]
    return L


def study_file_tree(sc, agg: Aggregate, summary: schema.StudySummary) -> dict[str, Any]:
    """The tree of the study's own study.h5: spec, summary, the points, and each replica's study.h5 linked."""
    points = STUDY_POINTS.node(summary)
    replicas = {f"r{e.index:02d}": storage.ExternalLink(f"{e.folder}/study.h5", "/")
                for e in summary.replica_list if e.reason is None}
    return {"spec": {"@attrs": {"scene": sc.to_dict(), "study": agg.spec.as_dict()}},
            "summary": {"@attrs": {"json": storage.to_json(summary.as_json(), indent=None)}},
            "points": points, "replicas": replicas}


def _settling(agg: Aggregate) -> dict[str, schema.Interval]:
    """What the fluidity model's transient predicts for ``drift_settled`` (no field without full-length runs)."""
    if not any(r.full_length for r in agg.runs):
        return {}
    iv, n = drift_settled(list(agg.runs), model=True)
    return {"drift_settled_model": interval(iv, "1", "the simple model's last-window elastic drift over its "
                                                     "periods-5-10 drift, integrated through each full-length "
                                                     f"run's modulation from its hold's state ({n} runs): "
                                                     "geometric mean per replica, then over replicas")}


def _arrest_entry(o) -> dict[str, Any]:
    """A replica's sigma_D_arrest, its bracket and whether its top level sits below the bracket (no fields without one)."""
    arrest = None if o.results is None else o.results.arrest_threshold
    if arrest is None or arrest.main is None:
        return {}
    m, spec = arrest.main, o.results.spec
    top = max(spec.sigma0) if spec.sigma0 else None
    below = None if top is None or not math.isfinite(m.lo) else bool(top < m.lo)
    return {"sigma_D_arrest": arrest.value, "sigma_D_arrest_ci": [m.lo, m.hi], "top_level_below_bracket": below}


def _arrest_over_replicas(agg: Aggregate) -> dict[str, schema.Interval]:
    """The thresholds from flow over replicas, with their ratios (no fields where no replica measured one)."""
    if not any(o.results is not None and o.results.arrest_threshold is not None for o in agg.replicas):
        return {}
    return {"sigma_D_arrest": interval(agg.sigma_D_arrest, "Pa", "each replica's dynamical threshold, the load "
                                                                 "at which its flow stops (drops from a flow, "
                                                                 "no fit), median over replicas"),
            "threshold_hysteresis": interval(agg.threshold_hysteresis, "1", "sigma_D_arrest / sigma_D_measured "
                                                                            "per replica, median over replicas"),
            "arrest_history_ratio": interval(agg.arrest_history_ratio, "1", "the last flow history's "
                                                                            "sigma_D_arrest over the first's, per "
                                                                            "replica (paired), median over "
                                                                            "replicas")}


def write_replicated(sc, agg: Aggregate, info: dict[str, RunInfo], out: Path, *, wall_s: float,
                     figure_formats: tuple[str, ...] = ("png",), costs: list[cost.ReplicaCost] | None = None,
                     timing: dict[str, Any] | None = None) -> schema.StudySummary:
    """Write the study's summary.json, study.h5, points.csv, report.md and (with figures) ``fig_replicas``.

    ``costs`` and ``timing`` as :func:`replicated_summary` takes them.
    """
    summary = replicated_summary(sc, agg, info, wall_s, costs=costs, timing=timing)
    data = summary.as_json()
    storage.write_tree(out / "study.h5", study_file_tree(sc, agg, summary))
    STUDY_POINTS.write_csv(summary, out)
    storage.write_json(out / "summary.json", data)
    drawn = []
    if figure_formats:
        from .figure_index import REPLICA_FIGURES
        from .per_replica import save_figure

        inputs = figure_inputs(summary)
        for f in REPLICA_FIGURES:
            fig = f.draw(inputs)
            if fig is not None:
                save_figure(fig, out, f.stem, f.dpi, figure_formats)
                drawn.append(f)
    storage.write_text(out / "report.md", replicated_report(summary, figures=drawn))
    return summary
