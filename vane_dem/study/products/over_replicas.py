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
from ..running.lengths import observation_periods
from ..per_replica.results import RunInfo
from .summary import finite_or_none
from ..judging.verdict import PointStats
from .cells import cell as _cell, ci as _ci
from .tables import COST, REPLICA_LIST, STUDY_POINTS, VERDICT

if TYPE_CHECKING:
    from .figure_index import FigureProduct

UNITS = {"sigma_Y": "Pa", "G": "Pa", "a": "1", "r": "1", "sigma_D": "Pa", "G_inphase": "Pa"}


def interval_json(iv: rp.Interval, units: str, method: str | None = None) -> dict[str, Any]:
    """A replica-level value: estimate, interval, units, how many replicas, and how."""
    out = {"value": iv.estimate, "ci": [iv.lo, iv.hi], "level": iv.level, "n_replicas": iv.n, "units": units,
           "method": method or iv.method}
    if not iv.finite:
        out["reason"] = iv.method or "not determined"
    return out


def verdict_json(agg: Aggregate) -> dict[str, dict]:
    """``summary.json`` ``verdict``: one entry per claim (estimate, ci, expected, status, n_runs, why)."""
    return {c.name: {k: v for k, v in c.as_dict().items() if k != "name"} for c in agg.claims}


def _median(vals: list[float]) -> float | None:
    vals = [v for v in vals if v is not None and math.isfinite(v)]
    return float(np.median(vals)) if vals else None


def point_json(agg: Aggregate, ps: PointStats, pc: cost.PointCost | None = None) -> dict[str, Any]:
    """One point over replicas: the single-packing keys at replica level, the replica statistics, its cost (``pc``)."""
    runs = [r for r in agg.runs if (r.level, r.delta_key, r.freq) == (ps.level, ps.delta_key, ps.freq)]
    drifting = [r for r in runs if r.drifting]
    gdot = _median([r.gamma_dot_inf for r in drifting])
    ratio_measured = _median([r.eta / r.eta_pred_measured for r in drifting if r.eta_pred_measured])
    eta_pred = _median([r.eta_pred for r in drifting])
    ratio = _median([r.eta / r.eta_pred for r in drifting if r.eta_pred])
    delta = _median([r.delta for r in runs])
    periods = [r.periods for r in runs if math.isfinite(r.periods)]
    out = {
        "name": f"level{ps.level:g}_delta{ps.delta_key:g}_f{ps.freq:g}", "sigma0_level": ps.level,
        "sigma0": _median([r.sigma0 for r in runs]), "delta_level": ps.delta_key, "delta": delta, "freq": ps.freq,
        "R_sigma": theory.r_sigma(delta, ps.freq) if delta else None, "status": "complete" if drifting else "no drift",
        "n_replicas": ps.n_replicas, "states": ps.states,
        "fraction_drifting": ps.fraction_drifting.estimate,
        "fraction_drifting_ci": [ps.fraction_drifting.lo, ps.fraction_drifting.hi],
        "gamma_dot_inf": gdot, "strain_per_cycle": ps.strain_per_cycle.estimate,
        "strain_per_cycle_ci": [ps.strain_per_cycle.lo, ps.strain_per_cycle.hi],
        "strain_per_cycle_gmean": ps.strain_per_cycle_gmean.estimate,
        "strain_per_cycle_gmean_ci": [ps.strain_per_cycle_gmean.lo, ps.strain_per_cycle_gmean.hi],
        "drifting_replicas_needed": ps.drifting_replicas_needed,
        "eta_dem": ps.eta_dem.estimate if drifting else None, "eta_dem_ci": [ps.eta_dem.lo, ps.eta_dem.hi],
        "eta_dem_gmean": ps.eta_dem_gmean.estimate, "eta_pred": eta_pred, "ratio": ratio if drifting else None,
        "periods": _median(periods), "periods_range": [min(periods), max(periods)] if periods else [None, None],
        # T_obs with the letter's threshold where the fit-free prediction has one, else the fit's
        "T_obs_periods": _median([r.t_obs if r.t_obs else observation_periods(r.sigma_D, r.delta) for r in runs]),
        **_time_course_json(drifting, runs),
        **_fit_free_json(ps, ratio_measured if drifting else None),
        **_cost_json(ps, pc, agg.spec.target_ci),
        # every run's own state, so that a reader can pair runs across studies on the same packings
        "runs": [{"replica": r.replica, "state": r.state.state, "why": r.state.why,
                  "gamma_dot_inf": finite_or_none(float(r.gamma_dot_inf)),
                  "excess": finite_or_none([float(r.state.excess.estimate), float(r.state.excess.lo),
                                            float(r.state.excess.hi)])} for r in runs],
        "units": {"sigma0": "Pa", "delta": "Pa", "freq": "Hz", "R_sigma": "Pa/s", "gamma_dot_inf": "1/s",
                  "strain_per_cycle": "1", "eta_dem": "Pa s", "eta_pred": "Pa s", "ratio": "1",
                  "periods": "1", "T_obs_periods": "1", "runs.gamma_dot_inf": "1/s", "runs.excess": "1/s",
                  "elastic_drift": "1", "elastic_drift_letter": "1", "eta_pred_measured": "Pa s",
                  "ratio_measured": "1", "core_seconds": "s", "core_seconds_parts": "s"},
    }
    if not drifting:
        out["reason"] = ps.reason
    return out


def _time_course_json(drifting: list, runs: list) -> dict[str, Any]:
    """The drift's time course over the drifting replicas (window by window), and the avalanches over all runs."""
    out: dict[str, Any] = {}
    by: dict[tuple[int, int], list[float]] = {}
    for r in drifting:
        for a, b, x in r.windows:
            by.setdefault((a, b), []).append(x)
    if by:
        wins = []
        for (a, b), xs in sorted(by.items()):
            iv = rp.replica_median(xs)
            wins.append({"start": a, "end": b, "n_replicas": len(xs), "elastic_drift": finite_or_none(float(iv.estimate)),
                         "ci": finite_or_none([float(iv.lo), float(iv.hi)])})
        out["drift_windows"] = wins
    counted = [r.avalanches for r in runs if r.avalanches is not None]
    if counted:
        n, periods = sum(c for c, _ in counted), sum(p for _, p in counted)
        out["avalanches"] = {"count": n, "periods": periods, "per_100": 100.0 * n / periods if periods else None}
    return out


def _cost_json(ps: PointStats, pc: cost.PointCost | None, target: float) -> dict[str, Any]:
    """Whether the point is decided, on how many replicas, and what it cost (core-s, from the records)."""
    gm = ps.strain_per_cycle_gmean
    out: dict[str, Any] = {
        "decided_replicas": ps.n_replicas - ps.states.get("undecided", 0),
        "decided": judge.point_decided(ps.states, ps.n_replicas, finite_or_none(float(gm.estimate)),
                                      finite_or_none([float(gm.lo), float(gm.hi)]), target)}
    if pc is None:
        out.update(core_seconds=None, core_seconds_reason="not costed")
        return out
    out.update(core_seconds=pc.core_s, core_seconds_parts=dict(pc.parts))
    if pc.reason is not None:
        out["core_seconds_reason"] = pc.reason
    return out


def _fit_free_json(ps: PointStats, ratio: float | None) -> dict[str, Any]:
    """A point's drift in the letter's units and its prediction without a fit (medians over drifting replicas)."""
    out: dict[str, Any] = {}
    for k in ("elastic_drift", "elastic_drift_letter", "eta_pred_measured"):
        iv = getattr(ps, k)
        out[k] = None if iv is None else iv.estimate
        out[f"{k}_ci"] = [None, None] if iv is None else [iv.lo, iv.hi]
    out["ratio_measured"] = ratio
    return out


def replicas_for_target(points: list[dict], target: float) -> dict[str, Any]:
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
        n, drifting, of = p.get("drifting_replicas_needed"), p["states"]["drifting"], p["n_replicas"]
        if n is not None and drifting:
            need[p["name"]] = math.ceil(n * of / drifting)
    worst = max(need, key=need.get) if need else None
    return {"target": target, "replicas": need.get(worst), "point": worst, "per_point": need,
            "method": "geometric mean's t interval of the drifting replicas' strain per cycle, at their present "
                      "log-scatter, over the share of the point's replicas that drift; largest over the points"}


def replicated_summary(sc, agg: Aggregate, info: dict[str, RunInfo], wall_s: float, *,
                       costs: list[cost.ReplicaCost] | None = None,
                       timing: dict[str, Any] | None = None) -> schema.StudySummary:
    """The top-level summary.json of a study over replicas, built and validated.

    ``wall_s`` is the wall time until the analysis started (s); ``costs``
    every replica's records costed (:func:`vane_dem.study.over_replicas.cost.replica_cost`;
    None: no point is costed); ``timing`` the rest of ``timing``
    (``wall_s``, ``analysis_wall_s``, ``workers``).
    """
    reps = []
    for o in agg.replicas:
        reps.append({"index": o.index, "seed": o.seed, "folder": f"replicas/r{o.index:02d}",
                     "sigma_Y": None if o.results is None else o.results.threshold.sigma_Y.value,
                     "sigma_D_measured": None if o.results is None or o.results.flow_threshold is None
                     else o.results.flow_threshold.value,
                     **_arrest_entry(o), "G_inphase": o.G_inphase, "reason": o.reason})
    pcs = cost.point_costs(costs) if costs is not None else {}
    points = [point_json(agg, ps, pcs.get((ps.level, ps.delta_key, ps.freq)) if costs is not None else None)
              for ps in agg.points]
    summary = {
        "layout": schema.LAYOUT, "layout_version": schema.LAYOUT_VERSION, "kind": "study", "vane_dem": __version__,
        "scene": sc.name,
        "units_system": "SI", "replicas": len(agg.replicas), "replica_list": reps,
        **{k: interval_json(getattr(agg, k), UNITS[k]) for k in ("sigma_Y", "sigma_D", "G", "a", "r")},
        "sigma_D_measured": interval_json(agg.sigma_D_measured, "Pa", "each replica's flow threshold by bisection on "
                                                                     "holds (no fit), median over replicas"),
        **_arrest_over_replicas(agg), **_settling_json(agg),
        "G_inphase": interval_json(agg.G_inphase, "Pa", "lock-in G' at the modulation frequency, median over each "
                                                        "replica's runs, then over replicas"),
        "fit_fixed_G": {"a": interval_json(agg.fixed_a, "1"), "sigma_D": interval_json(agg.fixed_sigma_D, "Pa"),
                        "method": "each replica's fit with G fixed to its own lock-in modulus |G*|^2/G' "
                                  "(eta_pred comes from it); medians over replicas"},
        "fit_comparison": {
            "G_free_over_G_lockin": interval_json(agg.G_free_over_lockin, "1"),
            "sigma_D_free_over_fixed": interval_json(agg.sigma_D_free_over_fixed, "1"),
            "eta_pred_from": "fit_fixed_G"},
        "verdict": verdict_json(agg), "points": points,
        "replicas_for_target": replicas_for_target(points, agg.spec.target_ci),
        "creep": [], "fig3_lines": {}, "fit": None,
        "fit_error": "one fit per replica: see replicas/rNN/summary.json (medians above)",
        "study": agg.spec.as_dict(),
        "runs": {k: {"reused": v.reused, "ok": v.ok, "wall_s": v.wall_s, "error": v.error} for k, v in info.items()},
        "timing": _timing_json(wall_s, costs, timing), "rearrangements": [],
        "unresolved_points": sum(1 for p in points if p["status"] != "complete"),
        "provenance": provenance.collect(scene=sc),
    }
    return schema.build(finite_or_none(summary))


def _timing_json(runs_wall_s: float, costs: list[cost.ReplicaCost] | None, timing: dict | None) -> dict[str, Any]:
    """``timing``: wall times of the invocation (s) and, where costed, every record's and packing's core-s."""
    out: dict[str, Any] = {"runs_wall_s": runs_wall_s, **(timing or {})}
    if costs is not None:
        runs = [c.runs_core_s for c in costs]
        packs = [c.packing_core_s for c in costs]
        out["runs_core_s"] = None if any(v is None for v in runs) else float(sum(runs))
        out["packings_core_s"] = None if any(v is None for v in packs) else float(sum(packs))
    return out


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


def _settling_json(agg: Aggregate) -> dict[str, Any]:
    """What the fluidity model's transient predicts for ``drift_settled`` (no key without full-length runs)."""
    if not any(r.full_length for r in agg.runs):
        return {}
    iv, n = drift_settled(list(agg.runs), model=True)
    return {"drift_settled_model": interval_json(iv, "1", "the simple model's last-window elastic drift over its "
                                                          "periods-5-10 drift, integrated through each full-length "
                                                          f"run's modulation from its hold's state ({n} runs): "
                                                          "geometric mean per replica, then over replicas")}


def _arrest_entry(o) -> dict[str, Any]:
    """A replica's sigma_D_arrest, its bracket and whether its top level sits below the bracket (no keys without one)."""
    arrest = None if o.results is None else o.results.arrest_threshold
    if arrest is None or arrest.main is None:
        return {}
    m, spec = arrest.main, o.results.spec
    top = max(spec.sigma0) if spec.sigma0 else None
    below = None if top is None or not math.isfinite(m.lo) else bool(top < m.lo)
    return {"sigma_D_arrest": arrest.value, "sigma_D_arrest_ci": [m.lo, m.hi], "top_level_below_bracket": below}


def _arrest_over_replicas(agg: Aggregate) -> dict[str, Any]:
    """The thresholds from flow over replicas, with their ratios (no keys where no replica measured one)."""
    if not any(o.results is not None and o.results.arrest_threshold is not None for o in agg.replicas):
        return {}
    return {"sigma_D_arrest": interval_json(agg.sigma_D_arrest, "Pa", "each replica's dynamical threshold, the load "
                                                                      "at which its flow stops (drops from a flow, "
                                                                      "no fit), median over replicas"),
            "threshold_hysteresis": interval_json(agg.threshold_hysteresis, "1", "sigma_D_arrest / sigma_D_measured "
                                                                                 "per replica, median over replicas"),
            "arrest_history_ratio": interval_json(agg.arrest_history_ratio, "1", "the last flow history's "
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

        for f in REPLICA_FIGURES:
            fig = f.draw(agg)
            if fig is not None:
                save_figure(fig, out, f.stem, f.dpi, figure_formats)
                drawn.append(f)
    storage.write_text(out / "report.md", replicated_report(summary, figures=drawn))
    return summary
