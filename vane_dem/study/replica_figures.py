"""The figures of a study over replicas: the letter's scalings seen through the packing-to-packing scatter.

One figure, ``fig_replicas``, four panels, from the classified runs of
:class:`vane_dem.study.aggregate.Aggregate` (pure drawing, SI units):

1. strain per cycle against delta (as the study names it: delta / sigma0
   or Pa) at the lowest frequency with several amplitudes, one thin line per replica
   and sigma0 level (drifting runs only), the median over replicas with
   its interval, and the letter's slope 1;
2. gamma_dot_inf against omega at fixed delta / sigma0, likewise, and slope 1;
3. the fraction drifting per point (Wilson interval) against delta;
4. eta_DEM / eta_pred per drifting run against R_sigma (without a fit where
   the study measured sigma_D, and the fit's), and 1.

and, where the study measured each replica's flow threshold,
``fig_elastic_drift`` (:func:`elastic_drift_figure`): every drifting run's
strain per cycle over delta / G against s / sqrt(1 - s^2), with the letter's
line.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from matplotlib.figure import Figure

from .aggregate import Aggregate
from .figures import panels, tidy_log_ticks

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


def _groups(agg: Aggregate, fixed, x):
    """{(level, fixed value): {replica: [(x, run)]}} over drifting runs."""
    out: dict = defaultdict(lambda: defaultdict(list))
    for r in agg.runs:
        if r.drifting:
            out[(r.level, fixed(r))][r.replica].append((x(r), r))
    return out


def _scaling(ax, agg: Aggregate, fixed, x, y, xlabel: str, ylabel: str, what: str) -> None:
    """One thin line per replica and level, the median per x with its interval, and a slope-1 guide."""
    groups = _groups(agg, fixed, x)
    levels = sorted({lv for lv, _ in groups})
    for (lv, fx), reps in sorted(groups.items()):
        c = _COLOURS[levels.index(lv) % len(_COLOURS)]
        for pts in reps.values():
            pts.sort(key=lambda p: p[0])
            ax.plot([p[0] for p in pts], [y(p[1]) for p in pts], color=c, lw=0.5, alpha=0.4)
        by_x: dict = defaultdict(list)
        for pts in reps.values():
            for px, r in pts:
                by_x[px].append(y(r))
        xs = sorted(k for k, v in by_x.items() if len(v) >= 1)
        med = [float(np.median(by_x[k])) for k in xs]
        ax.plot(xs, med, "o-", color=c, lw=1.4, ms=3, label=f"σ0/σ_Y level {lv:g} ({what} {fx:g})")
    if ax.lines:
        x0 = np.array(ax.get_xlim())
        y_all = [ln.get_ydata() for ln in ax.lines]
        ym = float(np.exp(np.mean(np.log(np.concatenate([np.asarray(v, float) for v in y_all])))))
        xm = float(np.sqrt(x0[0] * x0[1]))
        ax.plot(x0, ym * x0 / xm, "k--", lw=0.8, label="slope 1 (the letter)")
        ax.legend(fontsize=6)
    else:
        ax.text(0.5, 0.5, "no drifting run", ha="center", va="center", transform=ax.transAxes)
    ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel=ylabel)


def replica_figure(agg: Aggregate, fig: Figure | None = None) -> Figure | None:
    """The four panels of the module docstring; None without any classified run."""
    if not agg.runs:
        return None
    fig, axes = panels(4, fig=fig, cols=2, size=(4.6, 3.6))
    freqs, deltas = defaultdict(set), defaultdict(set)  # the amplitudes run at each frequency, and back
    for r in agg.runs:
        freqs[r.freq].add(r.delta_key)
        deltas[r.delta_key].add(r.freq)
    f_delta = min((f for f, ds in freqs.items() if len(ds) >= 2), default=None)
    # x is delta as the study names it (delta / sigma0 in a relative study): the same for every replica
    _scaling(axes[0], _only(agg, lambda r: r.freq == f_delta), lambda r: r.freq, lambda r: r.delta_key,
             lambda r: r.strain_per_cycle, "δ level: δ/σ0, or δ in Pa [dimensionless or Pa]",
             "strain per cycle [dimensionless]", "f Hz")
    # only the amplitudes run at several frequencies have a slope in omega (the rest would be lone dots)
    _scaling(axes[1], _only(agg, lambda r: len(deltas[r.delta_key]) >= 2), lambda r: r.delta_key,
             lambda r: 2 * np.pi * r.freq, lambda r: r.gamma_dot_inf, "ω [rad/s]", "γ̇∞ [1/s]", "δ level")
    ax = axes[2]
    for i, lv in enumerate(sorted({p.level for p in agg.points})):
        ps = sorted((p for p in agg.points if p.level == lv), key=lambda p: (p.freq, p.delta_key))
        xs = [p.delta_key + 0.002 * i * p.delta_key for p in ps]
        fr = [p.fraction_drifting for p in ps]
        est = np.array([f.estimate for f in fr])
        err = np.array([[e - f.lo, f.hi - e] for e, f in zip(est, fr)]).T
        ax.errorbar(xs, est, yerr=np.nan_to_num(err), fmt="o", ms=3, capsize=2, color=_COLOURS[i % len(_COLOURS)],
                    label=f"level {lv:g}")
    ax.set(xscale="log", ylim=(-0.05, 1.05), xlabel="δ level: δ/σ0, or δ in Pa [dimensionless or Pa]",
           ylabel="fraction drifting [dimensionless]")
    ax.legend(fontsize=6)
    ax = axes[3]
    free = [(r.R_sigma, r.eta / r.eta_pred_measured) for r in agg.runs if r.drifting and r.eta_pred_measured]
    fitted = [(r.R_sigma, r.eta / r.eta_pred) for r in agg.runs if r.drifting and r.eta_pred]
    if free:
        ax.plot(*zip(*free), "o", ms=3, color="tab:blue", alpha=0.7, label="drifting runs (measured G, σ_D)")
    if fitted:
        ax.plot(*zip(*fitted), "o", ms=3, mfc="none", color="tab:grey", alpha=0.7, label="drifting runs (the fit)")
    if free or fitted:
        ax.axhline(1.0, color="k", ls="--", lw=0.8, label="the letter")
        ax.legend(fontsize=6)
    else:
        ax.text(0.5, 0.5, "no drifting run", ha="center", va="center", transform=ax.transAxes)
    ax.set(xscale="log", yscale="log", xlabel="R_σ = 2ωδ/π [Pa/s]", ylabel="η_DEM / η_pred [dimensionless]")
    fig.suptitle("over replicas: thin lines one replica each, dots the median", fontsize=8)
    return tidy_log_ticks(fig)


def elastic_drift_figure(agg: Aggregate, ax=None) -> Figure | None:
    """Strain per cycle over delta / G against s / sqrt(1 - s^2) per drifting run, and the letter's line.

    s = sigma0 / sigma_D measured (no fit), G the replica's lock-in modulus;
    the letter's line is ``(sigma_dot_rms / (f delta)) x``, 4x for a triangle.
    Draws on ``ax`` if given; None when no run has a measured sigma_D.
    """
    runs = [r for r in agg.runs if r.s_factor is not None]
    if not runs:
        return None
    if ax is None:
        fig, (ax,) = panels(1, cols=1, size=(4.6, 3.6))
    else:
        fig = ax.figure
    levels = sorted({r.level for r in runs})
    for i, lv in enumerate(levels):
        pts = [(r.s_factor, r.elastic_drift) for r in runs if r.level == lv and r.drifting and r.elastic_drift]
        if pts:
            ax.plot(*zip(*pts), "o", ms=3, color=_COLOURS[i % len(_COLOURS)], alpha=0.8,
                    label=f"σ0/σ_Y level {lv:g}")
    others = [(r.s_factor, r.elastic_drift) for r in runs if not r.drifting and r.elastic_drift and r.elastic_drift > 0]
    if others:  # the runs that do not drift (yet), for scale: their strain per cycle is the hold's creep or noise
        ax.plot(*zip(*others), "o", ms=3, mfc="none", color="tab:grey", alpha=0.7, label="not drifting (undecided)")
    slopes = [r.elastic_drift_letter / r.s_factor for r in runs if r.elastic_drift_letter and r.s_factor]
    x = np.array([min(r.s_factor for r in runs) / 2, max(r.s_factor for r in runs) * 2])
    ax.plot(x, float(np.median(slopes)) * x, "k--", lw=0.8, label="the letter, (σ̇_rms/fδ) x")
    if not any(r.drifting and r.elastic_drift for r in runs):
        ax.text(0.5, 0.5, "no drifting run", ha="center", va="center", transform=ax.transAxes)
    ax.set(xscale="log", yscale="log", xlabel="s/√(1−s²), s = σ0/σ_D measured [dimensionless]",
           ylabel="strain per cycle / (δ/G) [dimensionless]")
    ax.legend(fontsize=6)
    return tidy_log_ticks(fig)


def _only(agg: Aggregate, keep) -> Aggregate:
    """``agg`` with only the runs that ``keep`` accepts (for one panel)."""
    from dataclasses import replace

    return replace(agg, runs=tuple(r for r in agg.runs if keep(r)))
