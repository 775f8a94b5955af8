"""report.md of one packing: its numbers read from its typed summary, the rest from its results.

:func:`render_markdown` is the one entry point; each section is a function
returning its lines.  Every number is read from the packing's typed
summary (:class:`~vane_dem.study.schema.ReplicaSummary`, what summary.json
holds), the tables of holds, points and rearrangements through
:data:`vane_dem.study.products.tables.TABLES` (the points' columns the same
objects as points.csv's).  From the results
(:class:`~vane_dem.study.per_replica.results.StudyResults`) it reads only
what the summary does not hold: the figures drawn, the records' late strain
against the fitted curves, and the grain count of the records' packing.
An undetermined number reads "—" or "n/a (reason)"; units are SI.
"""

from __future__ import annotations

import math

import numpy as np

from . import figure_index
# a number the tree holds as null, where the prose formats it as a float, reads "nan", as it did
from .cells import as_float as _nan, finite as _finite, fmt, unbounded
from ..per_replica.results import FitSummary, StudyResults, Value
from ..schema import FreeFit, ReplicaSummary
from ..specify.plan import CREEP, MODULATED
from ..specify.spec import PERIOD_MEAN
from .summary import summary_json
from .tables import CREEP as CREEP_TABLE, EVENTS, POINTS


def fmt_value(v: Value, digits: int = 3) -> str:
    """``value ± stderr units`` (no units for dimensionless), ``value units (unbounded)``, or ``n/a (reason)``."""
    if v.value is None:
        return f"n/a ({v.reason or 'not determined'})"
    u = f" {v.units}" if v.units not in (None, "1") else ""
    if v.stderr is not None and unbounded(v.value, v.stderr):
        return f"{v.value:.{digits}g}{u} (unbounded)"
    s = f"{v.value:.{digits}g}"
    if v.stderr is not None and not math.isnan(v.stderr):
        s += f" ± {v.stderr:.2g}"
    return s + u


def _parameters(s: ReplicaSummary) -> list[str]:
    sy, ff = s.sigma_Y, s.fit_fixed_G
    fixed = ff is not None

    def iv(x) -> str:
        return "-" if x is None else f"{fmt(x.value)} [{fmt(x.ci[0])}, {fmt(x.ci[1])}]"

    def both(name: str, digits: int = 3) -> str:
        held = fixed and name == "G" and getattr(ff, name).stderr == 0  # not fitted: held at the lock-in modulus
        right = (f"{ff.G.value:.{digits}g} Pa (held)" if held else fmt_value(getattr(ff, name), digits)) \
            if fixed else "-"
        return f"{fmt_value(getattr(s, name), digits)} | {right}"

    return ["## Parameters (value ± standard error; \"unbounded\" where the error reaches the value)", "",
            f"σ_Y (static threshold) = {fmt_value(sy, 4)} ({sy.method or ''}).  Lock-in at the modulation "
            f"frequency, median over the runs [interval]: G' = {iv(s.G_inphase)} Pa, |G*|²/G' = {iv(s.G_lockin)} Pa "
            "(the Maxwell modulus the fixed-G fit holds G at; G' alone is low by (f/ω)²).", "", _measured_line(s), "",
            "| parameter | free fit | fit with G fixed to the lock-in |G*|²/G' (predicts η) |", "|---|---|---|",
            f"| G | {both('G')} |", f"| a | {both('a')} |", f"| r | {both('r')} |",
            f"| σ_D = G sqrt(a/r) | {both('sigma_D')} |",
            f"| reduced χ² | {fmt(s.fit.chi2_red) if s.fit else '-'} | "
            f"{fmt(ff.chi2_red) if fixed else '-'} |", ""] + _fixed_lines(s)


def _probes(probes) -> str:
    return ", ".join(f"{p.sigma:.4g} Pa {p.state}" for p in probes)


def _measured_line(s: ReplicaSummary) -> str:
    """The flow threshold measured without a fit, beside σ_Y, and what it predicts."""
    ft = s.sigma_D_measured
    if ft is None:
        return "σ_D measured: none (`study.sigma_D_probes` = 0): η_pred comes from the fit alone."
    lo, hi = ft.ci
    head = (f"σ_D measured (no fit) = {fmt(ft.value, 4)} Pa, between {fmt(lo, 4)} and {fmt(hi, 4)} Pa"
            if ft.value is not None else f"σ_D measured: undetermined ({ft.reason})")
    arrest, sy = s.sigma_D_arrest, fmt(s.sigma_Y.value, 4)
    if arrest is None or arrest.ci is None:  # no drop bisection at all
        return (f"{head}, beside σ_Y = {sy} Pa: bisection on holds as long as the "
                f"creep holds ({_probes(ft.probes)}). η_pred without a fit (`eta_pred_measured`) takes it, with "
                "|G*|²/G' and each run's recorded RMS stress rate.")
    lines = [f"{head}, beside σ_Y = {sy} Pa: bisection on holds from rest ({_probes(ft.probes)})."]
    for h in arrest.histories:
        value = (f"{fmt(h.sigma_D_arrest, 4)} Pa, between {fmt(h.ci[0], 4)} and {fmt(h.ci[1], 4)} Pa"
                 if h.sigma_D_arrest is not None else f"undetermined ({h.reason})")
        lines.append(f"sigma_D_arrest after a flow at {h.load:.4g} Pa for {h.time:.3g} s (strain {_nan(h.strain):.3g} "
                     f"and {_nan(h.rate):.3g} 1/s at the drop) = {value}; drops: {_probes(h.probes)}.")
    if not arrest.histories:
        lines.append(f"sigma_D_arrest: undetermined ({arrest.reason}).")
    lines.append("η_pred without a fit (`eta_pred_measured`) takes sigma_D_arrest, the letter's dynamical threshold "
                 "(docs/thresholds.md), with |G*|²/G' and each run's recorded RMS stress rate.")
    return "  ".join(lines)


def _fixed_lines(s: ReplicaSummary) -> list[str]:
    """What the fixed-G fit says that the free one does not: its profile in σ_D, and how the two differ."""
    ff = s.fit_fixed_G
    if ff is None:
        # the fixed-G fit runs only where the lock-in measured a modulus; where it did, the fit says why it failed
        lockin = s.G_lockin.value if s.G_lockin is not None else None
        measured = lockin is not None and lockin > 0
        return ["No fit with G fixed: " + (s.fit_fixed_G_reason if measured else "no in-phase modulus was measured."),
                ""]
    L, pr = [], ff.sigma_D_profile
    if pr is not None:
        lo, hi = pr.ci
        grid = [x for x in pr.sigma_D if x is not None and math.isfinite(x)]
        if lo is None and hi is None:
            bracket = ("unbounded: the cost stays within the 95 % level over the whole grid"
                       + (f", {min(grid):.3g}-{max(grid):.3g} Pa" if grid else ""))
        elif lo is None or hi is None:
            side, edge = ("below", min(grid)) if lo is None else ("above", max(grid))
            bracket = (f"{'above' if lo is not None else 'below'} {fmt(lo if lo is not None else hi)} Pa, unbounded "
                       f"{side} (the grid ends at {edge:.3g} Pa)") if grid else "bounded on one side only"
        else:
            bracket = f"95 % interval [{fmt(lo)}, {fmt(hi)}] Pa"
        L.append(f"Cost profile in σ_D at G = {pr.G:.4g} Pa (a and the initial fluidities refitted at each σ_D): "
                 f"{bracket} (where the cost stays within {pr.delta_cost:.3g} of its minimum; figure "
                 "`fig_sigma_D_profile`).")
    if s.fit is not None:
        L.append(f"The free fit differs: G_free / G_lockin = {s.G.value / ff.G.value:.3g}, "
                 f"σ_D free / fixed = {s.sigma_D.value / ff.sigma_D.value:.3g}, "
                 f"a free / fixed = {s.a.value / ff.a.value:.3g}; its reduced χ² is {_nan(s.fit.chi2_red):.3g} against "
                 f"{_nan(ff.chi2_red):.3g}.  "
                 "The standard errors of the fixed fit are given G (the interval of the lock-in is not propagated).")
    return L + [""]


def _fit_how(f: FreeFit) -> list[str]:
    """How the fit ran and what its errors mean."""
    return [f"Fit: {f.n_samples} strain samples from {len(f.f0)} records (creep holds and modulated runs "
            f"together), from {f.start.fit_skip_s:g} s after the load on; "
            f"{'converged' if f.success else 'stopped at budget'} after {f.nfev} evaluations of its best start; "
            f"{f.n_starts} start{'' if f.n_starts == 1 else 's'}, {f.nfev_all_starts} evaluations in all in "
            f"{fmt(f.wall_s_all_starts, 2)} s. One initial "
            "fluidity per σ0 (the runs at one σ0 are loaded alike and agree until the modulation starts). "
            f"Standard errors from the Jacobian and the residual scale, inflated ×{_nan(f.stderr_inflation):.2g} for "
            f"the residuals' lag-1 correlation {_nan(f.residual_lag1_correlation):.2f}. The errors are statistical "
            "only: they do not cover the model's own inadequacy for this DEM."
            + ("" if f.uncertainty == "available" else f" **No standard errors:** {f.uncertainty}."), "",
            "The first part of each hold is left out because a step load rings the vane and the packing "
            "(inertia, elastic waves) for a few ms, and the fluidity model has no inertia: fitted through it, "
            "that transient dominates the residuals and G, a and r become degenerate (G·a ≈ const).", ""]


def _conditioning(f: FreeFit) -> list[str]:
    """The correlation matrix of the fitted parameters, and a warning where they are nearly degenerate."""
    cr = [[_nan(v) for v in row] for row in f.corr_ln_G_a_r]
    cs = [[_nan(v) for v in row] for row in f.corr_ln_G_a_sigmaD]
    conds = {"G_a_r": f.cond_corr.G_a_r, "G_a_sigmaD": f.cond_corr.G_a_sigmaD}
    L = ["Correlation matrix of the fitted (ln G, ln a, ln r) "
         f"(condition number {fmt(conds['G_a_r'], 3)}; in (ln G, ln a, ln σ_D) "
         f"{fmt(conds['G_a_sigmaD'], 3)}):", "", "| | ln G | ln a | ln r |", "|---|---|---|---|"]
    for name, row in zip(("ln G", "ln a", "ln r"), cr):
        L.append(f"| {name} | " + " | ".join(f"{v:+.3f}" for v in row) + " |")
    L.append("")
    pairs = []
    for names, c in ((("ln G", "ln a", "ln r"), cr), (("ln G", "ln a", "ln σ_D"), cs)):
        pairs += [(abs(c[i][j]), c[i][j], names[i], names[j]) for i in range(3) for j in range(i + 1, 3)]
    _, worst, n1, n2 = max(pairs)
    # a condition number the tree holds as null was not finite: an infinitely ill-conditioned matrix
    cond = max([v if v is not None and math.isfinite(v) else math.inf for v in conds.values()] or [0.0])
    if abs(worst) > 0.95 or cond > 1e3:
        L += [f"**Identifiability.** The largest parameter correlation is {worst:+.4f} ({n1}, {n2}) and the "
              f"condition number of the correlation matrix reaches {cond:.2g}: the records constrain a "
              "combination of the parameters much better than each one; the individual standard errors are "
              "those of a nearly degenerate fit.", ""]
    return L


def _minima(f: FreeFit) -> list[str]:
    """One sentence on the other minima; their table is the replica's summary.json (``fit.local_minima``)."""
    if len(f.local_minima) <= 1:
        return []
    costs = sorted(m.cost for m in f.local_minima)
    sd = [m.sigma_D for m in f.local_minima]
    return [f"The cost has {len(f.local_minima)} distinct minima (fits from different starts); the lowest is kept, "
            f"the next {costs[1] / costs[0] - 1:.2%} above its cost; their σ_D spans {min(sd):.3g}-{max(sd):.3g} Pa. "
            "Each minimum, with its parameters and errors, is in this replica's summary.json (`fit.local_minima`).",
            ""]


def _adequacy(s: ReplicaSummary, fs: FitSummary) -> list[str]:
    """Whether the fitted modulus agrees with the elastic response, and whether the model fits to the noise."""
    f, L = s.fit, []
    G0, G = f.start.G0, s.G.value
    if G0 and G and (G / G0 > 2.0 or G0 / G > 2.0):
        L += [f"**Modulus.** The fitted G = {G:.3g} Pa differs from the elastic modulus of the in-phase response "
              f"to the modulation, {G0:.3g} Pa, by a factor {max(G / G0, G0 / G):.2g}: the best fit buys the drift "
              "at the expense of the elastic response, so one parameter set of the simple model does not "
              "describe both in this DEM.", ""]
    chi2 = _finite(f.chi2_red)
    if chi2 is not None:
        per = ", ".join(f"{k} {_nan(v) / f.noise_scale[k]:.2g}" if _finite(f.noise_scale.get(k)) else f"{k} {_nan(v):.2g}"
                        for k, v in f.rms_residual.items())
        verdict = ("the model describes the records to within their noise" if chi2 < 2 else
                   "the model does **not** describe the DEM records to within their noise (a systematic mismatch, "
                   "not noise)")
        unit = "bin-mean noise" if f.target == PERIOD_MEAN else "sample noise"
        L += [f"**Adequacy.** Reduced χ² = {chi2:.3g}: {verdict}. RMS residual per record in units of its "
              f"{unit}: {per}.", ""]
    L += _late_increments(fs)
    return L


def late_increment_ratio(t, gamma, gm) -> float | None:
    """DEM over model of the strain gained over the second half of a fit window (None if the model gains none).

    Each end is the mean over a tenth of the window (the noise of one sample
    does not decide it).  Below 1 on a hold: the DEM arrests faster than the
    model's logarithmic creep; on a modulated run, its drift slows faster.
    """
    t, gamma, gm = (np.asarray(x, dtype=float) for x in (t, gamma, gm))
    tm, span = 0.5 * (t[0] + t[-1]), 0.1 * (t[-1] - t[0])
    mid, end = np.abs(t - tm) <= span / 2, t >= t[-1] - span
    if not (mid.any() and end.any()):
        return None
    dm = float(np.mean(gm[end]) - np.mean(gm[mid]))
    if not (math.isfinite(dm) and abs(dm) > 0):
        return None
    return float(np.mean(gamma[end]) - np.mean(gamma[mid])) / dm


def _late_increments(fs: FitSummary) -> list[str]:
    """What the model misses late in the records: the strain gained over each window's second half, DEM / model."""
    rows = []
    for fr in fs.records:
        if fr.name in fs.curves:
            ratio = late_increment_ratio(fr.t, fr.gamma, fs.curves[fr.name][1])
            if ratio is not None:
                rows.append((fr.kind, fr.name, ratio))
    if not rows:
        return []

    def said(kind):
        xs = [x for k, _, x in rows if k == kind]
        return f"{kind} median {np.median(xs):.2g} ({min(xs):.2g}-{max(xs):.2g}, {len(xs)} records)" if xs else None
    parts = [x for x in (said(CREEP), said(MODULATED)) if x]
    fast = [n for k, n, x in rows if k == CREEP and x < 0.5]
    L = [f"**Late strain, DEM / model** (the strain gained over the second half of each fitted window): "
         f"{'; '.join(parts)}."]
    if fast:
        L[-1] += (f" The holds {', '.join(fast)} arrest faster than the model's logarithmic creep "
                  "(under half its late strain).")
    return L + [""]


def _fit_section(s: ReplicaSummary, fs: FitSummary) -> list[str]:
    """The fluidity fit: how it ran, how well conditioned it is, whether the model describes the records."""
    if s.fit is None:
        return [f"Fit failed: {s.fit_error}"] if s.fit_error else []
    return _fit_how(s.fit) + _conditioning(s.fit) + _minima(s.fit) + _adequacy(s, fs)


def _creep_section(summary: ReplicaSummary) -> list[str]:
    return ["## Creep holds (no modulation)", "", *CREEP_TABLE.markdown(summary), ""]


def _points_section(summary: ReplicaSummary) -> list[str]:
    L = ["## Modulated points", "", *POINTS.markdown(summary), ""]
    unres = [p for p in summary.points if p.drift is not None and not p.drift.resolved]
    if unres:
        L.append("**Resolution.** " + " ".join(
            f"At σ0 = {p.sigma0:.3g} Pa, δ = {p.delta:.3g} Pa, f = {p.freq:g} Hz the measured drift "
            f"{_nan(p.drift.gamma_dot_inf):.3g} 1/s is below what the run length can resolve "
            f"(±{_nan(p.drift.resolution):.2g} 1/s): no viscosity is given for it." for p in unres))
    else:
        L.append("**Resolution.** Every measured drift is resolved: each 95 % interval excludes zero.")
    L.append("")
    nonlin = [p for p in summary.points if p.drift is not None and not p.drift.linear]
    L += [f"- {p.name}: {p.drift.note}." for p in nonlin] + ([""] if nonlin else [])
    if summary.fig3_lines:
        L += ["Linear fits γ̇∞ = k R_σ + c (weighted by the drift errors):", ""]
        L += [f"- σ0 = {ln.sigma0:g} Pa: k = {_nan(ln.slope):.3g} ± {_nan(ln.slope_stderr):.2g} 1/Pa, "
              f"c = {_nan(ln.intercept):.3g} ± {_nan(ln.intercept_stderr):.2g} 1/s" for ln in summary.fig3_lines.values()]
        L.append("")
    return L


def _figures_section(res: StudyResults) -> list[str]:
    """Each figure the study drew (:data:`vane_dem.study.products.figure_index.FIGURES`), linked, with its caption."""
    L = ["## Figures", "",
         "PNG files; a study run with `--format svg` (or `pdf`) has a vector copy of each beside it. "
         "Strain is dimensionless; panels are titled by σ0, δ and f.", ""]
    for f in figure_index.shown(res):
        L += f.markdown()
    return L


FILES = [
    "## Files", "",
    "`study.h5` (all runs and fits, layout in `vane_dem.storage`), `summary.json`, `runs/*.h5` (raw records), "
    "`csv/*.csv` (the rheometer table of `vane-dem export`: point, segment, time, torques, angle, angular "
    "velocity, shear stress, strain in %, shear rate, viscosity).", "",
]


def _events_section(res: StudyResults, summary: ReplicaSummary) -> list[str]:
    if not EVENTS.shows(summary):
        return []
    L = ["## Rearrangements", "", *EVENTS.markdown(summary)]
    for f in figure_index.shown(res, "rearrangements"):
        L += ["", *f.markdown()]
    for e in summary.rearrangements:
        if e.status == "complete":
            L += [f"![events {e.name}]({e.maps_figure})", ""]
    return L


def grains_text(res: StudyResults) -> str:
    """How many grains the runs simulated: after the vane's placement (from a record's packing), else poured."""
    for rec in res.records.values():
        n = (rec.meta.get("packing") or {}).get("n_grains")
        if n is not None:
            return f"{n} grains after the vane's placement"
    return f"{res.scene.n_grains_inserted} grains poured"


def render_markdown(res: StudyResults, summary: ReplicaSummary | None = None) -> str:
    """The whole report.md of one packing: its tables from its typed summary (``summary``, built from ``res``
    where not given), its prose from ``res``."""
    summary = summary if summary is not None else summary_json(res)
    L = [f"# vane_dem study: scene `{summary.scene}`", "",
         "Granular vane rheometer driven as an Atwood machine (LAMMPS DEM, "
         f"{grains_text(res)}), compared with the secular-drift scenario of the fluidity model.", ""]
    L += _parameters(summary)
    L += _fit_section(summary, res.fit)
    L.append("")
    L += _creep_section(summary)
    L += _points_section(summary)
    L += _figures_section(res)
    L += _events_section(res, summary)
    L += FILES
    return "\n".join(L)
