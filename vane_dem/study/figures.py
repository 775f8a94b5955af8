"""The study's figures, drawn from :class:`~vane_dem.study.results.StudyResults`.

Each ``*_figure`` function returns a matplotlib Figure and saves nothing;
:mod:`vane_dem.study.products` decides where it goes.

* :func:`strain_figure` (``fig2_strain.png``) -- strain versus time at each
  sigma0, the creep hold and the modulated runs, modulation shaded (the
  letter's Fig. 2);
* :func:`rate_figure` (``fig3_rate.png``) -- gamma_dot_inf versus
  R_sigma = 2 omega delta / pi with a weighted straight line per sigma0
  (Fig. 3), and its inset eta* = eta / sqrt(1 - sigma0^2/sigma_D^2) versus
  R_sigma with the secular-drift prediction;
* :func:`fit_figure` (``fig_fit.png``) -- every fitted record with the fitted model over it;
* :func:`events_rate_figure` (``fig_events_rate.png``) -- each run's event
  rate with k f(t) of the fitted model.
"""

from __future__ import annotations

import math

import numpy as np

from .plan import CREEP, RAMP
from .results import StudyResults


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def strain_figure(res: StudyResults):
    """Strain versus time per sigma0: the hold (red) and the modulated runs, modulation shaded."""
    plt, spec = pyplot(), res.spec
    s0s = list(spec.sigma0)
    fig, axes = plt.subplots(1, len(s0s), figsize=(4.2 * len(s0s), 3.4), squeeze=False)
    for ax, s0 in zip(axes[0], s0s):
        t_m = None
        for r in res.runs:
            if r.sigma0 != s0 or r.name not in res.records or r.role == RAMP:
                continue
            rec = res.records[r.name]
            if r.role == CREEP:
                ax.plot(rec["time"], rec["gamma"], color="tab:red", lw=1.2, label="hold (no modulation)")
            else:
                ax.plot(rec["time"], rec["gamma"], lw=0.8, label=f"δ={r.delta:g} Pa, f={r.freq:g} Hz")
                t_m = r.scene.ramp_time + spec.t_w
        if t_m is not None:
            ax.axvspan(t_m, t_m + spec.modulation_time, color="0.9", zorder=0)
        ax.set_title(f"σ0 = {s0:g} Pa")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("γ")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _rate_points(ax, ax2, res: StudyResults, i: int, s0: float, model: bool) -> None:
    """One sigma0 on both panels: the drifts with their intervals, the line, eta* and the model's drifts."""
    c = f"C{i}"
    pq = [(p, q) for p, q in res.compared() if p.sigma0 == s0 and p.complete]
    if not pq:
        return
    x = np.array([p.R_sigma for p, _ in pq])
    y = np.array([p.drift.gamma_dot_inf for p, _ in pq])
    lo = np.array([p.drift.ci[0] for p, _ in pq])
    hi = np.array([p.drift.ci[1] for p, _ in pq])
    ok = np.array([p.drift.resolved for p, _ in pq])
    ax.errorbar(x, y, yerr=[y - lo, hi - y], fmt="none", ecolor=c, capsize=3)
    ax.plot(x[ok], y[ok], "o", color=c, label=f"σ0 = {s0:g} Pa")
    ax.plot(x[~ok], y[~ok], "o", mfc="none", color=c, label=f"σ0 = {s0:g} Pa (unresolved)" if (~ok).any() else None)
    line = next((ln for ln in res.fig3_lines if ln.sigma0 == s0), None)
    if line:
        xx = np.linspace(0, x.max() * 1.1, 20)
        ax.plot(xx, line.slope * xx + line.intercept, "-", color=c, lw=1)
    for p, q in pq:
        if q.eta_star is not None:
            ax2.plot(p.R_sigma, q.eta_star, "o", color=c)
    pred = [q.prediction.gamma_dot_inf if q.prediction is not None else None for _, q in pq]
    if model and all(v is not None for v in pred):
        ax.plot(x, pred, "x", color=c, ms=7, label=f"model, σ0 = {s0:g} Pa")


def rate_figure(res: StudyResults):
    """Fig. 3: gamma_dot_inf versus R_sigma with a line per sigma0; inset eta* with the secular-drift law."""
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    sD, G = res.fit.sigma_D.value, res.fit.G.value
    model = bool(G and sD)
    for i, s0 in enumerate(res.spec.sigma0):
        _rate_points(ax, ax2, res, i, s0, model)
    if model:
        allx = np.array([p.R_sigma for p in res.points])
        xx = np.linspace(allx.min() * 0.8, allx.max() * 1.2, 50)
        # eta* = G sigma_D / Sigma_dot with Sigma_dot = R_sigma for a triangle, pi R_sigma / (2 sqrt 2) for a sine
        fac = 1.0 if res.points and res.points[0].waveform == "triangle" else math.pi / (2 * math.sqrt(2))
        ax2.plot(xx, G * sD / (fac * xx), "k--", lw=1, label="secular drift, fitted G, σ_D")
        ax2.legend(fontsize=7)
    ax.axhline(0, color="0.6", lw=0.5)
    ax.set_xlabel("R_σ = 2ωδ/π (Pa/s)")
    ax.set_ylabel("γ̇∞ (1/s)")
    ax.legend(fontsize=7)
    ax.set_title("Fig. 3: mean strain rate")
    ax2.set_xlabel("R_σ (Pa/s)")
    ax2.set_ylabel("η* = η / sqrt(1 - σ0²/σ_D²) (Pa s)")
    ax2.set_title("inset: normalised viscosity")
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    fig.tight_layout()
    return fig


def fit_figure(res: StudyResults):
    """Every fitted record (grey) with the fitted model's strain over it (blue)."""
    plt = pyplot()
    frecs = res.fit.records
    n = max(1, len(frecs))
    cols = min(4, n)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    for ax, fr in zip(axes.flat, frecs):
        ax.plot(fr.t, fr.gamma, color="0.5", lw=0.8, label="DEM")
        if fr.name in res.fit.curves:
            t, gm = res.fit.curves[fr.name]
            ax.plot(t, gm, color="tab:blue", lw=0.8, label="fit")
        ax.set_title(fr.name, fontsize=8)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def events_rate_figure(res: StudyResults):
    """The event rate of every run with a complete rearrangement analysis, and f(t) / k of the fitted model.

    Returns None when no run has one.
    """
    entries = [e for e in res.rearrangements if e.status == "complete"]
    if not entries:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(len(entries), 1, figsize=(7, 1.9 * len(entries) + 0.6), squeeze=False, sharex=True)
    for ax, e in zip(axes[:, 0], entries):
        ax.plot(e.results.times, e.results.rate, ".-", lw=0.8, color="0.3", label="event rate (DEM)")
        c = e.correlation
        if c is not None and e.fluidity is not None and c.k and math.isfinite(c.k):
            ax.plot(e.fluidity.t, np.asarray(e.fluidity.f) / c.k, color="tab:blue", lw=0.8,
                    label=f"f(t) / k, fitted model (r = {c.pearson_r:.2f})")
        ax.set_ylabel("m⁻³ s⁻¹", fontsize=7)
        ax.set_title(e.name, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    return fig
