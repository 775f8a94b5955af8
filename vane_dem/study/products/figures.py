"""The study's figures, drawn from :class:`~vane_dem.study.per_replica.results.StudyResults`.

Every function here draws into what it is given -- an Axes for a one-panel
figure, a Figure to fill with panels -- or, given nothing, into a new
:class:`matplotlib.figure.Figure` (no pyplot state), and returns that Figure;
none saves anything: :mod:`vane_dem.study.products.per_replica` decides file names and
formats.  A function returns None where the study has nothing to draw.
Axis labels name the quantity in words and carry its SI unit in brackets; a
dimensionless one (strain, a ratio, not %) has no bracket.  Legends stand
beside or below the axes, never over the data (:func:`legend_beside`,
:func:`figure_legend`), and a panel is titled in the letter's terms (sigma0,
delta, f), not by its run's file name (:func:`run_title`).

Study-wide figures (the per-run ones are in :mod:`vane_dem.study.products.run_figures`):

* :func:`strain_figure` -- strain versus time at each sigma0, the creep hold
  and the modulated runs, modulation shaded (the letter's Fig. 2);
* :func:`rate_figure` -- gamma_dot_inf versus R_sigma = 2 omega delta / pi
  with a weighted straight line per sigma0 (Fig. 3), beside its inset;
* :func:`eta_star_figure` -- the inset alone: eta* = eta / sqrt(1 -
  sigma0^2/sigma_D^2) versus R_sigma per sigma0 with the secular-drift law;
* :func:`creep_compliance_figure` -- J(t) = gamma / sigma0 of each creep
  hold against the time since the load, log time;
* :func:`fit_figure` -- every fitted record with the fitted model over it;
* :func:`residuals_figure` -- record minus fitted strain per record;
* :func:`events_rate_figure` -- each run's event rate with f(t) / k of the fitted model.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from ..specify.plan import CREEP, RAMP
from ..per_replica.results import StudyResults

TIME = "time t [s]"
STRAIN = "strain γ"
STRESS = "shear stress σ [Pa]"
RATE = "drift rate γ̇∞ [1/s]"
R_SIGMA = "stress rate R_σ = 2ωδ/π [Pa/s]"
ETA_STAR = "reduced viscosity η* [Pa s]"  # η / sqrt(1 − σ0²/σ_D²): the title and the report say so
COMPLIANCE = "creep compliance J = γ/σ0 [1/Pa]"


def legend_beside(ax, **kw) -> None:
    """The axes' legend to their right, outside the data (constrained layout makes room for it)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False,
                  fontsize=kw.pop("fontsize", 7), **kw)


def legend_below(ax, ncol: int = 2) -> None:
    """The axes' legend under their x label, outside the data (for a panel that shares its row)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=ncol, frameon=False, fontsize=7)


def figure_legend(fig: Figure, ax, ncol: int = 4) -> None:
    """One legend for a grid of like panels (the lines of ``ax``), below them all, outside every panel."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(ncol, len(handles)), frameon=False,
                   fontsize=7)


def run_title(res: StudyResults, name: str) -> str:
    """A record's panel title in the letter's terms: the hold at sigma0, or sigma0, delta and f of a modulated run."""
    run = next((r for r in res.runs if r.name == name), None)
    if run is None:
        return name
    if run.role == RAMP:
        return "stress ramp (σ_Y)"
    if run.role == CREEP:
        return f"hold at σ0 = {run.sigma0:.3g} Pa"
    if not run.freq:  # a hold of another role (a sigma_D probe): no modulation
        return f"constant load σ0 = {run.sigma0:.3g} Pa"
    return f"σ0 = {run.sigma0:.3g} Pa, δ = {run.delta:.3g} Pa, f = {run.freq:g} Hz"


def panels(n: int, *, fig: Figure | None = None, cols: int = 3, size: tuple[float, float] = (3.4, 2.7),
           sharex: bool = False) -> tuple[Figure, list]:
    """``n`` panels on a grid of at most ``cols`` columns, in ``fig`` or a new constrained-layout Figure.

    Parameters
    ----------
    n : int
        Number of panels (at least 1).
    fig : Figure, optional
        Where to draw; default a new Figure of ``size`` (in, per panel).
    cols : int
        Most panels in a row.
    size : (float, float)
        Width and height of one panel, in.
    sharex : bool
        Share the time axis between panels.

    Returns
    -------
    fig, axes : Figure, list of Axes
        Exactly ``n`` axes: the grid's spare cells are removed, not hidden,
        so ``fig.axes`` counts the panels.
    """
    n = max(1, n)
    cols = max(1, min(cols, n))
    rows = int(math.ceil(n / cols))
    if fig is None:
        fig = Figure(figsize=(size[0] * cols, size[1] * rows + 0.3), layout="constrained")
    axes = list(fig.subplots(rows, cols, squeeze=False, sharex=sharex).ravel())
    for ax in axes[n:]:
        fig.delaxes(ax)
    return fig, axes[:n]


def _mantissa(x: float) -> float:
    return x / 10.0 ** math.floor(math.log10(x) + 1e-12)


def tidy_log_ticks(fig: Figure) -> Figure:
    """Label log axes that span a few decades with short numbers (0.12, 600), never crowded powers of ten.

    Matplotlib labels every minor tick of an axis spanning under about two
    decades as ``2 x 10^-1``, ``3 x 10^-1``, ..., and the labels run into
    each other.  Under a decade every tick is labelled ``%g``; up to three,
    the decades and the 2s and 5s between them.
    """
    def every(x, _):
        return f"{x:g}"

    def decades_2_5(x, _):
        return f"{x:g}" if x > 0 and any(abs(_mantissa(x) - m) < 1e-6 for m in (1.0, 2.0, 5.0)) else ""

    for ax in fig.axes:
        for axis, scale, lim in ((ax.xaxis, ax.get_xscale(), ax.get_xlim()),
                                 (ax.yaxis, ax.get_yscale(), ax.get_ylim())):
            if scale != "log" or not min(lim) > 0:
                continue
            span = math.log10(max(lim) / min(lim))
            if span < 1.0:
                axis.set_minor_formatter(FuncFormatter(every))
                axis.set_major_formatter(FuncFormatter(every))
            elif span < 3.0:
                axis.set_minor_formatter(FuncFormatter(decades_2_5))
                axis.set_major_formatter(FuncFormatter(every))
    return fig


def one_panel(ax=None, size: tuple[float, float] = (5.0, 3.6)):
    """``(figure, ax)``: the given Axes and its figure, or a new Figure of ``size`` (in) with one Axes."""
    if ax is None:
        ax = Figure(figsize=size, layout="constrained").add_subplot()
    return ax.figure, ax


def sigma0_color(res: StudyResults, sigma0: float) -> str:
    """The colour of one sigma0, the same in every figure (matplotlib's cycle C0, C1, ... in the study's order)."""
    s0s = list(res.spec.sigma0)
    return f"C{s0s.index(sigma0) if sigma0 in s0s else len(s0s)}"


def note(ax, text: str) -> None:
    """A centred sentence on an empty panel saying why it is empty."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=8, wrap=True)


def strain_figure(res: StudyResults, fig: Figure | None = None) -> Figure:
    """Strain versus time per sigma0: the hold (black) and the modulated runs, modulation shaded (Fig. 2).

    Parameters
    ----------
    res : StudyResults
    fig : Figure, optional
        Where to draw (one panel per sigma0); default a new one.
    """
    spec = res.spec
    drawn = {s0: [r for r in res.runs if r.sigma0 == s0 and r.name in res.records and r.role != RAMP]
             for s0 in spec.sigma0}
    # each legend line below a panel takes ~0.2 in: without the room, constrained layout gives up on the margins
    # and clips the y label (the letter's six lines a panel did)
    lines = max(map(len, drawn.values()), default=0)
    fig, axes = panels(len(spec.sigma0), fig=fig, cols=len(spec.sigma0), size=(4.2, 2.6 + 0.2 * max(lines, 4)))
    for ax, s0 in zip(axes, spec.sigma0):
        t_m, t_end = None, None
        for r in drawn[s0]:
            rec = res.records[r.name]
            if r.role == CREEP:
                # black: the modulated runs take the colour cycle, red among them
                ax.plot(rec["time"], rec["gamma"], color="k", lw=1.2, label="hold (no modulation)")
            else:
                ax.plot(rec["time"], rec["gamma"], lw=0.8, label=f"δ = {r.delta:.3g} Pa, f = {r.freq:g} Hz")
                t_m = r.scene.ramp_time + spec.t_w
                t_end = max(t_end or 0.0, t_m + r.scene.protocol.modulation_time)  # lengthened runs differ
        if t_m is not None:
            ax.axvspan(t_m, t_end, color="0.9", zorder=0)
        ax.set(title=f"σ0 = {s0:.3g} Pa", xlabel=TIME, ylabel=STRAIN)
        legend_below(ax, ncol=1)
    return fig


def draw_rate(ax, res: StudyResults) -> None:
    """Fig. 3 on ``ax``: gamma_dot_inf (1/s) with its interval versus R_sigma (Pa/s), a line per sigma0.

    Open symbols are unresolved drifts; crosses the fitted model's prediction.
    """
    fs = res.predicting_fit  # the fit the predictions (crosses) come from
    model = bool(fs.G.value and fs.sigma_D.value)
    for s0 in res.spec.sigma0:
        c = sigma0_color(res, s0)
        pq = [(p, q) for p, q in res.compared() if p.sigma0 == s0 and p.complete]
        if not pq:
            continue
        x = np.array([p.R_sigma for p, _ in pq])
        y = np.array([p.drift.gamma_dot_inf for p, _ in pq])
        lo, hi = (np.array([p.drift.ci[k] for p, _ in pq]) for k in (0, 1))
        ok = np.array([p.drift.resolved for p, _ in pq])
        ax.errorbar(x, y, yerr=[y - lo, hi - y], fmt="none", ecolor=c, capsize=3)
        ax.plot(x[ok], y[ok], "o", color=c, label=f"σ0 = {s0:.3g} Pa")
        if (~ok).any():
            ax.plot(x[~ok], y[~ok], "o", mfc="none", color=c, label=f"σ0 = {s0:.3g} Pa (unresolved)")
        line = next((ln for ln in res.fig3_lines if ln.sigma0 == s0), None)
        if line:
            xx = np.linspace(0, x.max() * 1.1, 20)
            ax.plot(xx, line.slope * xx + line.intercept, "-", color=c, lw=1)
        pred = [q.prediction.gamma_dot_inf if q.prediction is not None else None for _, q in pq]
        if model and all(v is not None for v in pred):
            ax.plot(x, pred, "x", color=c, ms=7, label=f"model, σ0 = {s0:.3g} Pa")
    ax.axhline(0, color="0.6", lw=0.5)
    ax.set(xlabel=R_SIGMA, ylabel=RATE, title="Fig. 3: mean strain rate")
    legend_below(ax)


def _eta_star_points(ax, res: StudyResults, s0: float, scale: float | None) -> bool:
    """One sigma0's eta* with error bars from eta_dem_ci, and its unresolved points' lower bounds; True if any."""
    c = sigma0_color(res, s0)
    pts = [p for p in res.points if p.sigma0 == s0 and p.complete]
    if scale is None or not pts:
        return False
    # the interval of eta* is eta_dem's scaled: sigma_D's own error is left out (it moves every point together)
    res_ = [p for p in pts if p.eta_dem is not None]
    if res_:
        x = np.array([p.R_sigma for p in res_])
        y = np.array([p.eta_dem * scale for p in res_])
        lo = np.array([(p.eta_dem_ci or (p.eta_dem, p.eta_dem))[0] * scale for p in res_])
        hi = np.array([(p.eta_dem_ci or (p.eta_dem, p.eta_dem))[1] * scale for p in res_])
        ax.errorbar(x, y, yerr=[y - lo, hi - y], fmt="o", color=c, capsize=3, label=f"σ0 = {s0:.3g} Pa")
    bounds = [p for p in pts if p.eta_dem is None and p.eta_dem_lower_bound]
    if bounds:
        ax.plot([p.R_sigma for p in bounds], [p.eta_dem_lower_bound * scale for p in bounds], "^", mfc="none",
                color=c, label=f"σ0 = {s0:.3g} Pa, lower bound (drift unresolved)")
    return bool(res_ or bounds)


def draw_eta_star(ax, res: StudyResults) -> None:
    """The inset of Fig. 3 on ``ax``: eta* (Pa s) versus R_sigma (Pa/s) per sigma0, and the secular-drift law.

    eta* = eta_DEM / sqrt(1 - sigma0^2/sigma_D^2) with sigma_D of the fit that
    predicts (G fixed to the lock-in where there is one);
    its error bars are each point's 95 % interval ``eta_dem_ci`` scaled
    alike.  The law is eta* = G sigma_D / Sigma_dot, Sigma_dot the RMS
    stress rate (R_sigma for a triangle, pi R_sigma / (2 sqrt 2) for a sine).
    """
    sD, G = res.predicting_fit.sigma_D.value, res.predicting_fit.G.value
    drawn = False
    for s0 in res.spec.sigma0:
        scale = 1.0 / math.sqrt(1.0 - (s0 / sD) ** 2) if sD and sD > s0 else None
        drawn |= _eta_star_points(ax, res, s0, scale)
    if G and sD and res.points:
        allx = np.array([p.R_sigma for p in res.points])
        xx = np.geomspace(allx.min() * 0.8, allx.max() * 1.2, 50)
        fac = 1.0 if res.points[0].waveform == "triangle" else math.pi / (2 * math.sqrt(2))
        ax.plot(xx, G * sD / (fac * xx), "k--", lw=1, label="secular drift, fitted G, σ_D")
        drawn = True
    ax.set(xlabel=R_SIGMA, ylabel=ETA_STAR, title="η* = η/√(1 − σ0²/σ_D²) (inset of Fig. 3)")
    if drawn:
        ax.set_xscale("log")
        ax.set_yscale("log")
        legend_below(ax)
    else:
        note(ax, "no η*: it needs a resolved drift and a fitted σ_D above σ0")


def rate_figure(res: StudyResults, fig: Figure | None = None) -> Figure:
    """Fig. 3: gamma_dot_inf versus R_sigma (left) and its inset eta* versus R_sigma (right).

    Parameters
    ----------
    res : StudyResults
    fig : Figure, optional
        Where to draw (two panels); default a new one.
    """
    fig, (ax, ax2) = panels(2, fig=fig, cols=2, size=(4.6, 3.7))
    draw_rate(ax, res)
    draw_eta_star(ax2, res)
    return tidy_log_ticks(fig)


def eta_star_figure(res: StudyResults, ax=None) -> Figure:
    """The inset of Fig. 3 alone (:func:`draw_eta_star`) on ``ax`` or a new Figure."""
    fig, ax = one_panel(ax)
    draw_eta_star(ax, res)
    return tidy_log_ticks(fig)


def creep_compliance_figure(res: StudyResults, ax=None) -> Figure | None:
    """Creep compliance J(t) = gamma / sigma0 (1/Pa) of each hold against t - t_load (s), log time.

    On log time the log-creep law gamma = c0 + c1 ln(t - t_load) of each hold
    (dashed) is a straight line; the dotted line is where the modulated runs
    start modulating (t_w after the load).  None without a creep hold.
    """
    holds = [c for c in res.creep if c.name in res.records]
    if not holds:
        return None
    fig, ax = one_panel(ax)
    loads = {r.name: r.scene.ramp_time for r in res.runs}
    for c in holds:
        rec, col = res.records[c.name], sigma0_color(res, c.sigma0)
        dt = rec["time"] - loads.get(c.name, 0.0)
        sel = dt > 0  # log time: only after the load
        ax.plot(dt[sel], rec["gamma"][sel] / c.sigma0, color=col, lw=1.0, label=f"σ0 = {c.sigma0:.3g} Pa")
        lc = c.log_creep
        if all(v is not None and math.isfinite(v) for v in (lc.c0, lc.c1)):
            ax.plot(dt[sel], (lc.c0 + lc.c1 * np.log(dt[sel])) / c.sigma0, "--", color=col, lw=0.8,
                    label=f"log law, dγ/d ln t = {lc.c1:.3g}")
    ax.axvline(res.spec.t_w, color="0.5", ls=":", lw=0.8, label="modulation starts (modulated runs)")
    ax.set_xscale("log")
    ax.set(xlabel="time since the load t − t_load [s]", ylabel=COMPLIANCE, title="creep holds: compliance")
    legend_beside(ax)
    return fig


def fit_figure(res: StudyResults, fig: Figure | None = None) -> Figure:
    """Every fitted record (grey), the free fit's strain (blue) and the fixed-G fit's (orange); not fitted: shaded."""
    frecs = res.fit.records
    fig, axes = panels(len(frecs), fig=fig, cols=4, size=(3.3, 2.6))
    for ax, fr in zip(axes, frecs):
        ax.plot(fr.t, fr.gamma, color="0.5", lw=0.8, label="DEM")
        if fr.t_fit > fr.t[0]:
            ax.axvspan(fr.t[0], fr.t_fit, color="0.92", zorder=0, label="not fitted")
        if fr.name in res.fit.curves:
            t, gm = res.fit.curves[fr.name]
            ax.plot(t, gm, color="tab:blue", lw=0.8, label="free fit")
        if res.fit_fixed is not None and fr.name in res.fit_fixed.curves:
            t, gm = res.fit_fixed.curves[fr.name]
            ax.plot(t, gm, color="tab:orange", lw=0.8, ls="--", label="G fixed to G'")
        ax.set_title(run_title(res, fr.name), fontsize=8)
    for ax in axes:
        ax.set_xlabel(TIME, fontsize=7)
        ax.set_ylabel(STRAIN, fontsize=7)
        ax.tick_params(labelsize=7)
    if frecs:
        figure_legend(fig, axes[0])
    else:
        note(axes[0], f"nothing fitted: {res.fit.reason}")
    return fig


def sigma_D_profile_figure(res: StudyResults, fig: Figure | None = None) -> Figure | None:
    """The fixed-G fit's cost against sigma_D: its points, the 95 % level and the bracket it gives; None without it.

    The bracket (shaded) is where the cost stays below the 95 % level; an end
    beyond the grid is drawn to the grid's edge and said so in its label.
    The cost rises by decades from its minimum, so the y axis is symlog,
    linear within the 95 % level: the well and its walls both show.
    """
    pr = res.profile
    if pr is None:
        return None
    fig, axes = panels(1, fig=fig, cols=1, size=(5.6, 4.2))
    ax = axes[0]
    sd, cost = np.array(pr.sigma_D), np.array(pr.cost)
    best = float(np.nanmin(cost)) if np.isfinite(cost).any() else math.nan
    ax.plot(sd, cost - best, "o-", color="tab:orange", ms=4, lw=1.0, zorder=3,
            label=f"cost, G fixed = {pr.G:.3g} Pa")
    ax.axhline(pr.delta_cost, color="0.4", ls=":", lw=0.8, label=f"95 % level (+{pr.delta_cost:.3g})")
    lo, hi = pr.ci
    if sd.size:
        a = lo if lo is not None else float(np.nanmin(sd))
        b = hi if hi is not None else float(np.nanmax(sd))
        if lo is None and hi is None:
            said = "95 % bracket: the whole grid (σ_D unbounded by this fit)"
        else:
            said = ("95 % bracket [" + (f"{lo:.3g}" if lo is not None else "beyond the grid") + ", "
                    + (f"{hi:.3g}" if hi is not None else "beyond the grid") + "] Pa")
        ax.axvspan(a, b, color="tab:orange", alpha=0.15, zorder=0, label=said)
        for x in (lo, hi):  # its edges, visible however narrow the bracket
            if x is not None:
                ax.axvline(x, color="tab:orange", ls="--", lw=0.7)
    if res.fit.result is not None:
        ax.axvline(res.fit.result.sigma_D, color="tab:blue", lw=0.8, label="σ_D of the free fit")
    if res.flow_threshold is not None and math.isfinite(res.flow_threshold.value):
        ax.axvline(res.flow_threshold.value, color="k", lw=0.8, ls="--", label="σ_D measured by holds")
    ax.axvline(max(res.spec.sigma0), color="0.6", lw=0.6, ls="-.", label="largest σ0")
    lin = max(pr.delta_cost, 1e-12)
    ax.set_yscale("symlog", linthresh=lin)
    ax.set_ylim(bottom=-0.05 * lin)  # the grid's minimum is 0: just above the axis, not on it
    ax.set(xscale="log", xlabel="flow threshold σ_D [Pa]", ylabel="fit cost above its minimum",
           title="fit with G fixed: cost profile in σ_D")
    legend_below(ax)
    return tidy_log_ticks(fig)


def residuals_figure(res: StudyResults, fig: Figure | None = None) -> Figure | None:
    """Record minus fitted strain against time, one panel per fitted record; ± its sample noise shaded.

    A systematic shape here (rather than noise about zero) is the model's
    inadequacy that the reduced chi^2 of the report summarises.  None without
    fitted curves.
    """
    fitted = [fr for fr in res.fit.records if fr.name in res.fit.curves]
    if not fitted:
        return None
    noise = res.fit.result.noise_scale if res.fit.result is not None else {}
    fig, axes = panels(len(fitted), fig=fig, cols=4, size=(3.3, 2.4))
    for ax, fr in zip(axes, fitted):
        t, gm = res.fit.curves[fr.name]
        resid = np.interp(t, fr.t, fr.gamma) - gm  # the curve is on the record's own samples; interp is exact there
        s = noise.get(fr.name)
        if s is not None and math.isfinite(s):
            ax.axhspan(-s, s, color="0.9", zorder=0, label="± sample noise")
        ax.axhline(0, color="0.6", lw=0.5)
        ax.plot(t, resid, color="tab:purple", lw=0.7, label="DEM − fit")
        ax.set_title(f"{run_title(res, fr.name)}\nRMS {np.sqrt(np.mean(resid**2)):.2g}", fontsize=8)
        ax.set_xlabel(TIME, fontsize=7)
        ax.set_ylabel("strain residual γ_DEM − γ_fit", fontsize=7)
        ax.tick_params(labelsize=7)
    figure_legend(fig, axes[0])
    return fig


def events_rate_figure(res: StudyResults, fig: Figure | None = None) -> Figure | None:
    """The event rate of every run with a complete rearrangement analysis, and f(t) / k of the fitted model.

    Returns None when no run has one.
    """
    entries = [e for e in res.rearrangements if e.status == "complete"]
    if not entries:
        return None
    fig, axes = panels(len(entries), fig=fig, cols=1, size=(7.0, 1.9))
    for ax, e in zip(axes, entries):
        ax.plot(e.results.times, e.results.rate, ".-", lw=0.8, color="0.3", label="event rate (DEM)")
        c = e.correlation
        if c is not None and e.fluidity is not None and c.k and math.isfinite(c.k):
            ax.plot(e.fluidity.t, np.asarray(e.fluidity.f) / c.k, color="tab:blue", lw=0.8,
                    label=f"f(t) / k, fitted model (r = {c.pearson_r:.2f})")
        ax.set_ylabel("event rate [m⁻³ s⁻¹]", fontsize=7)
        ax.set_xlabel(TIME, fontsize=7)
        ax.set_title(run_title(res, e.name), fontsize=8)
        ax.tick_params(labelsize=7)
        legend_beside(ax, fontsize=6)
    return fig
