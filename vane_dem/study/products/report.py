"""report.md: the study in words and tables, built from :class:`~vane_dem.study.per_replica.results.StudyResults`.

:func:`render_markdown` is the one entry point; each section is a function
returning its lines.  The tables of holds, points and rearrangements are
those of :data:`vane_dem.study.products.tables.TABLES`, read from the
packing's typed summary (the points' columns the same objects as
points.csv's); the prose reads the results.  Numbers are those of summary.json (an
undetermined one reads "—" or "n/a (reason)"); units are SI.
"""

from __future__ import annotations

import math

import numpy as np

from ...measure import fit
from . import figure_index
from .cells import finite as _finite, fmt, unbounded
from ..per_replica.results import FitSummary, StudyResults, Value
from ..schema import ReplicaSummary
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


def _parameters(res: StudyResults) -> list[str]:
    fs, sy, ff = res.fit, res.threshold.sigma_Y, res.fit_fixed
    fixed = ff is not None and ff.result is not None
    gi, gm = res.inphase, res.lockin_modulus

    def iv(x) -> str:
        return "-" if x is None else f"{fmt(x.estimate)} [{fmt(x.lo)}, {fmt(x.hi)}]"


    def both(name: str, digits: int = 3) -> str:
        held = fixed and name == "G" and getattr(ff, name).stderr == 0  # not fitted: held at the lock-in modulus
        right = (f"{ff.G.value:.{digits}g} Pa (held)" if held else fmt_value(getattr(ff, name), digits)) \
            if fixed else "-"
        return f"{fmt_value(getattr(fs, name), digits)} | {right}"

    return ["## Parameters (value ± standard error; \"unbounded\" where the error reaches the value)", "",
            f"σ_Y (static threshold) = {fmt_value(sy, 4)} ({sy.method or ''}).  Lock-in at the modulation "
            f"frequency, median over the runs [interval]: G' = {iv(gi)} Pa, |G*|²/G' = {iv(gm)} Pa (the Maxwell "
            "modulus the fixed-G fit holds G at; G' alone is low by (f/ω)²).", "", _measured_line(res), "",
            "| parameter | free fit | fit with G fixed to the lock-in |G*|²/G' (predicts η) |", "|---|---|---|",
            f"| G | {both('G')} |", f"| a | {both('a')} |", f"| r | {both('r')} |",
            f"| σ_D = G sqrt(a/r) | {both('sigma_D')} |",
            f"| reduced χ² | {fmt(fs.result.chi2_red) if fs.result else '-'} | "
            f"{fmt(ff.result.chi2_red) if fixed else '-'} |", ""] + _fixed_lines(res)


def _measured_line(res: StudyResults) -> str:
    """The flow threshold measured without a fit, beside σ_Y, and what it predicts."""
    ft = res.flow_threshold
    if ft is None:
        return "σ_D measured: none (`study.sigma_D_probes` = 0): η_pred comes from the fit alone."
    probes = ", ".join(f"{p.sigma:.4g} Pa {p.state}" for p in ft.probes)
    head = (f"σ_D measured (no fit) = {fmt(ft.value, 4)} Pa, between {fmt(ft.lo, 4)} and {fmt(ft.hi, 4)} Pa"
            if math.isfinite(ft.value) else f"σ_D measured: undetermined ({ft.reason})")
    arrest = res.arrest_threshold
    if arrest is None or arrest.main is None:
        return (f"{head}, beside σ_Y = {fmt(res.threshold.sigma_Y.value, 4)} Pa: bisection on holds as long as the "
                f"creep holds ({probes}). η_pred without a fit (`eta_pred_measured`) takes it, with |G*|²/G' and "
                "each run's recorded RMS stress rate.")
    lines = [f"{head}, beside σ_Y = {fmt(res.threshold.sigma_Y.value, 4)} Pa: bisection on holds from rest "
             f"({probes})."]
    for h, b in zip(arrest.histories, arrest.bisections):
        drops = ", ".join(f"{p.sigma:.4g} Pa {p.state}" for p in b.probes)
        value = (f"{fmt(b.value, 4)} Pa, between {fmt(b.lo, 4)} and {fmt(b.hi, 4)} Pa" if math.isfinite(b.value)
                 else f"undetermined ({b.reason})")
        lines.append(f"sigma_D_arrest after a flow at {h.load:.4g} Pa for {h.time:.3g} s (strain {h.strain:.3g} and "
                     f"{h.rate:.3g} 1/s at the drop) = {value}; drops: {drops}.")
    if not arrest.histories:
        lines.append(f"sigma_D_arrest: undetermined ({arrest.main.reason}).")
    lines.append("η_pred without a fit (`eta_pred_measured`) takes sigma_D_arrest, the letter's dynamical threshold "
                 "(docs/thresholds.md), with |G*|²/G' and each run's recorded RMS stress rate.")
    return "  ".join(lines)


def _fixed_lines(res: StudyResults) -> list[str]:
    """What the fixed-G fit says that the free one does not: its profile in σ_D, and how the two differ."""
    ff, pr, fs = res.fit_fixed, res.profile, res.fit
    if ff is None or ff.result is None:
        return ["No fit with G fixed: " + ("no in-phase modulus was measured." if ff is None else ff.reason), ""]
    L = []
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
    if fs.result is not None:
        f, x = fs.result, ff.result
        L.append(f"The free fit differs: G_free / G_lockin = {f.G / x.G:.3g}, "
                 f"σ_D free / fixed = {f.sigma_D / x.sigma_D:.3g}, "
                 f"a free / fixed = {f.a / x.a:.3g}; its reduced χ² is {f.chi2_red:.3g} against {x.chi2_red:.3g}.  "
                 "The standard errors of the fixed fit are given G (the interval of the lock-in is not propagated).")
    return L + [""]


def _fit_how(fs: FitSummary) -> list[str]:
    """How the fit ran and what its errors mean."""
    f = fs.result
    return [f"Fit: {f.n_samples} strain samples from {len(f.f0)} records (creep holds and modulated runs "
            f"together), from {fs.start.fit_skip_s:g} s after the load on; "
            f"{'converged' if f.success else 'stopped at budget'} after {f.nfev} evaluations of its best start; "
            f"{f.n_starts} start{'' if f.n_starts == 1 else 's'}, {f.nfev_all_starts} evaluations in all in "
            f"{fmt(f.wall_s_all_starts, 2)} s. One initial "
            "fluidity per σ0 (the runs at one σ0 are loaded alike and agree until the modulation starts). "
            f"Standard errors from the Jacobian and the residual scale, inflated ×{f.inflation:.2g} for "
            f"the residuals' lag-1 correlation {f.rho_lag1:.2f}. The errors are statistical "
            "only: they do not cover the model's own inadequacy for this DEM."
            + ("" if f.uncertainty == "available" else f" **No standard errors:** {f.uncertainty}."), "",
            "The first part of each hold is left out because a step load rings the vane and the packing "
            "(inertia, elastic waves) for a few ms, and the fluidity model has no inertia: fitted through it, "
            "that transient dominates the residuals and G, a and r become degenerate (G·a ≈ const).", ""]


def _conditioning(f: fit.FitResult) -> list[str]:
    """The correlation matrix of the fitted parameters, and a warning where they are nearly degenerate."""
    cr = np.asarray(f.corr_G_a_r).tolist()
    cs = np.asarray(f.corr_G_a_sigmaD).tolist()
    L = ["Correlation matrix of the fitted (ln G, ln a, ln r) "
         f"(condition number {fmt(f.cond_corr.get('G_a_r'), 3)}; in (ln G, ln a, ln σ_D) "
         f"{fmt(f.cond_corr.get('G_a_sigmaD'), 3)}):", "", "| | ln G | ln a | ln r |", "|---|---|---|---|"]
    for name, row in zip(("ln G", "ln a", "ln r"), cr):
        L.append(f"| {name} | " + " | ".join(f"{v:+.3f}" for v in row) + " |")
    L.append("")
    pairs = []
    for names, c in ((("ln G", "ln a", "ln r"), cr), (("ln G", "ln a", "ln σ_D"), cs)):
        pairs += [(abs(c[i][j]), c[i][j], names[i], names[j]) for i in range(3) for j in range(i + 1, 3)]
    _, worst, n1, n2 = max(pairs)
    cond = max([v if math.isfinite(v) else math.inf for v in f.cond_corr.values()] or [0.0])
    if abs(worst) > 0.95 or cond > 1e3:
        L += [f"**Identifiability.** The largest parameter correlation is {worst:+.4f} ({n1}, {n2}) and the "
              f"condition number of the correlation matrix reaches {cond:.2g}: the records constrain a "
              "combination of the parameters much better than each one; the individual standard errors are "
              "those of a nearly degenerate fit.", ""]
    return L


def _minima(f: fit.FitResult) -> list[str]:
    """One sentence on the other minima; their table is the replica's summary.json (``fit.local_minima``)."""
    if len(f.local_minima) <= 1:
        return []
    costs = sorted(m.cost for m in f.local_minima)
    sd = [m.sigma_D for m in f.local_minima]
    return [f"The cost has {len(f.local_minima)} distinct minima (fits from different starts); the lowest is kept, "
            f"the next {costs[1] / costs[0] - 1:.2%} above its cost; their σ_D spans {min(sd):.3g}-{max(sd):.3g} Pa. "
            "Each minimum, with its parameters and errors, is in this replica's summary.json (`fit.local_minima`).",
            ""]


def _adequacy(fs: FitSummary) -> list[str]:
    """Whether the fitted modulus agrees with the elastic response, and whether the model fits to the noise."""
    f, L = fs.result, []
    G0, G = fs.start.G0, fs.G.value
    if G0 and G and (G / G0 > 2.0 or G0 / G > 2.0):
        L += [f"**Modulus.** The fitted G = {G:.3g} Pa differs from the elastic modulus of the in-phase response "
              f"to the modulation, {G0:.3g} Pa, by a factor {max(G / G0, G0 / G):.2g}: the best fit buys the drift "
              "at the expense of the elastic response, so one parameter set of the simple model does not "
              "describe both in this DEM.", ""]
    chi2 = _finite(f.chi2_red)
    if chi2 is not None:
        per = ", ".join(f"{k} {v / f.noise_scale[k]:.2g}" if _finite(f.noise_scale.get(k)) else f"{k} {v:.2g}"
                        for k, v in f.rms_residual.items())
        verdict = ("the model describes the records to within their noise" if chi2 < 2 else
                   "the model does **not** describe the DEM records to within their noise (a systematic mismatch, "
                   "not noise)")
        unit = "bin-mean noise" if fs.target == PERIOD_MEAN else "sample noise"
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


def _fit_section(fs: FitSummary) -> list[str]:
    """The fluidity fit: how it ran, how well conditioned it is, whether the model describes the records."""
    if fs.result is None:
        return [f"Fit failed: {fs.error}"] if fs.error else []
    return _fit_how(fs) + _conditioning(fs.result) + _minima(fs.result) + _adequacy(fs)


def _creep_section(summary: ReplicaSummary) -> list[str]:
    return ["## Creep holds (no modulation)", "", *CREEP_TABLE.markdown(summary), ""]


def _points_section(res: StudyResults, summary: ReplicaSummary) -> list[str]:
    L = ["## Modulated points", "", *POINTS.markdown(summary), ""]
    unres = [p for p in res.points if p.complete and not p.drift.resolved]
    if unres:
        L.append("**Resolution.** " + " ".join(
            f"At σ0 = {p.sigma0:.3g} Pa, δ = {p.delta:.3g} Pa, f = {p.freq:g} Hz the measured drift "
            f"{p.drift.gamma_dot_inf:.3g} 1/s is below what the run length can resolve (±{p.drift.resolution:.2g} "
            "1/s): no viscosity is given for it." for p in unres))
    else:
        L.append("**Resolution.** Every measured drift is resolved: each 95 % interval excludes zero.")
    L.append("")
    nonlin = [p for p in res.points if p.complete and not p.drift.linear]
    L += [f"- {p.name}: {p.drift.note}." for p in nonlin] + ([""] if nonlin else [])
    if res.fig3_lines:
        L += ["Linear fits γ̇∞ = k R_σ + c (weighted by the drift errors):", ""]
        L += [f"- σ0 = {ln.sigma0:g} Pa: k = {ln.slope:.3g} ± {ln.slope_stderr:.2g} 1/Pa, "
              f"c = {ln.intercept:.3g} ± {ln.intercept_stderr:.2g} 1/s" for ln in res.fig3_lines]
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
    for e in res.rearrangements:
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
    sc = res.scene
    L = [f"# vane_dem study: scene `{sc.name}`", "",
         "Granular vane rheometer driven as an Atwood machine (LAMMPS DEM, "
         f"{grains_text(res)}), compared with the secular-drift scenario of the fluidity model.", ""]
    L += _parameters(res)
    L += _fit_section(res.fit)
    L.append("")
    L += _creep_section(summary)
    L += _points_section(res, summary)
    L += _figures_section(res)
    L += _events_section(res, summary)
    L += FILES
    return "\n".join(L)
