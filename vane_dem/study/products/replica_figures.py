"""The figures of a study over replicas: the letter's scalings seen through the packing-to-packing scatter.

One figure, ``fig_replicas``, four panels, from the classified runs and the
points of :class:`~vane_dem.study.products.figure_inputs.FigureInputs`, read
from the study's summary (pure drawing, SI units):

1. strain per cycle against delta (as the study names it: delta / sigma0
   or Pa) at the lowest frequency with several amplitudes, one thin line per replica
   and sigma0 level (drifting runs only), the median over replicas, and
   the letter's slope 1;
2. gamma_dot_inf against omega at fixed delta / sigma0, likewise, and slope 1;
3. the fraction drifting per point (Wilson interval) against delta, one
   marker per frequency, set side by side so that no point hides another;
4. eta_DEM / eta_pred per drifting run against R_sigma (filled: without a
   fit, where the study measured sigma_D; open grey: the fit's), one marker
   per frequency, and 1.

Legends stand below their panels, labels in the letter's terms.

and, where the study measured each replica's flow threshold,
``fig_elastic_drift`` (:func:`elastic_drift_figure`): every drifting run's
strain per cycle over delta / G against s / sqrt(1 - s^2), with the letter's
line.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from matplotlib.figure import Figure

from .figure_inputs import FigureInputs
from .figures import RATE, R_SIGMA, legend_beside, legend_below, note, panels, tidy_log_ticks

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
#: one marker per modulation frequency, so that points at different frequencies are told apart on any x axis
_MARKERS = ("o", "s", "^", "D", "v", "P")


def level_text(agg: FigureInputs, level: float) -> str:
    """A sigma0 level in the letter's terms: ``σ0 = 0.45 σ_Y`` or ``σ0 = 0.9 σ_D`` (relative study), ``σ0 = 4 Pa``."""
    # inputs without their spec (assembled by hand) read as the letter's: levels relative to sigma_Y
    if not getattr(agg.spec, "relative", True):
        return f"σ0 = {level:g} Pa"
    return f"σ0 = {level:g} {'σ_D' if getattr(agg.spec, 'by_sigma_D', False) else 'σ_Y'}"


def delta_text(agg: FigureInputs, delta_key: float) -> str:
    """An amplitude as the study names it: ``δ/σ0 = 0.12`` or ``δ = 0.5 Pa``."""
    return f"δ/σ0 = {delta_key:g}" if getattr(agg.spec, "delta_fraction", True) else f"δ = {delta_key:g} Pa"


def delta_label(agg: FigureInputs) -> str:
    """The amplitude axis: one quantity, in words, with its unit where it has one."""
    return "modulation amplitude δ/σ0" if getattr(agg.spec, "delta_fraction", True) else "modulation amplitude δ [Pa]"


def _groups(agg: FigureInputs, fixed, x):
    """{(level, fixed value): {replica: [(x, run)]}} over drifting runs."""
    out: dict = defaultdict(lambda: defaultdict(list))
    for r in agg.runs:
        if r.drifting:
            out[(r.level, fixed(r))][r.replica].append((x(r), r))
    return out


def _scaling(ax, agg: FigureInputs, fixed, x, y, xlabel: str, ylabel: str, what) -> None:
    """One thin line per replica and level, the median per x, and a slope-1 guide; ``what(v)`` names the fixed value."""
    groups = _groups(agg, fixed, x)
    levels = sorted({lv for lv, _ in groups})
    fixeds = sorted({fx for _, fx in groups})
    for (lv, fx), reps in sorted(groups.items()):
        # a colour per level, a marker and line style per fixed value: two amplitudes at one level stay apart
        c = _COLOURS[levels.index(lv) % len(_COLOURS)]
        k = fixeds.index(fx)
        style = _MARKERS[k % len(_MARKERS)] + ("-", "--", ":", "-.")[k % 4]
        for pts in reps.values():
            pts.sort(key=lambda p: p[0])
            ax.plot([p[0] for p in pts], [y(p[1]) for p in pts], color=c, lw=0.5, alpha=0.4)
        by_x: dict = defaultdict(list)
        for pts in reps.values():
            for px, r in pts:
                by_x[px].append(y(r))
        xs = sorted(k for k, v in by_x.items() if len(v) >= 1)
        med = [float(np.median(by_x[k])) for k in xs]
        ax.plot(xs, med, style, color=c, lw=1.4, ms=4, label=f"{level_text(agg, lv)}, {what(fx)}: median")
    if ax.lines:
        x0 = np.array(ax.get_xlim())
        y_all = [ln.get_ydata() for ln in ax.lines]
        ym = float(np.exp(np.mean(np.log(np.concatenate([np.asarray(v, float) for v in y_all])))))
        xm = float(np.sqrt(x0[0] * x0[1]))
        ax.plot(x0, ym * x0 / xm, "k--", lw=0.8, label="slope 1 (the letter)")
        ax.plot([], [], color="0.5", lw=0.5, label="one replica")
        legend_below(ax)
    else:
        note(ax, "no drifting run")
    ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel=ylabel)


def replica_figure(agg: FigureInputs, fig: Figure | None = None) -> Figure | None:
    """The four panels of the module docstring; None without any classified run."""
    if not agg.runs:
        return None
    fig, axes = panels(4, fig=fig, cols=2, size=(4.6, 4.2))
    freqs, deltas = defaultdict(set), defaultdict(set)  # the amplitudes run at each frequency, and back
    for r in agg.runs:
        freqs[r.freq].add(r.delta_key)
        deltas[r.delta_key].add(r.freq)
    f_delta = min((f for f, ds in freqs.items() if len(ds) >= 2), default=None)
    # x is delta as the study names it (delta / sigma0 in a relative study): the same for every replica
    _scaling(axes[0], _only(agg, lambda r: r.freq == f_delta), lambda r: r.freq, lambda r: r.delta_key,
             lambda r: r.strain_per_cycle, delta_label(agg), "strain per cycle", lambda f: f"f = {f:g} Hz")
    axes[0].set_title("strain per cycle against δ" + ("" if f_delta is None else f" at f = {f_delta:g} Hz"),
                      fontsize=9)
    # only the amplitudes run at several frequencies have a slope in omega (the rest would be lone dots)
    _scaling(axes[1], _only(agg, lambda r: len(deltas[r.delta_key]) >= 2), lambda r: r.delta_key,
             lambda r: 2 * np.pi * r.freq, lambda r: r.gamma_dot_inf, "angular frequency ω = 2πf [rad/s]", RATE,
             lambda d: delta_text(agg, d))
    axes[1].set_title("drift rate against ω at fixed δ", fontsize=9)
    all_freqs = sorted({p.freq for p in agg.points})
    ax = axes[2]
    levels = sorted({p.level for p in agg.points})
    for i, lv in enumerate(levels):
        for j, f in enumerate(all_freqs):
            ps = sorted((p for p in agg.points if p.level == lv and p.freq == f), key=lambda p: p.delta_key)
            if not ps:
                continue
            # side by side on the log axis (3 % a frequency, 1 % a level): points at one delta do not hide each other
            shift = 1.0 + 0.03 * (j - (len(all_freqs) - 1) / 2) + 0.01 * i
            est = np.array([p.fraction_drifting.estimate for p in ps])
            err = np.array([[e - p.fraction_drifting.lo, p.fraction_drifting.hi - e] for e, p in zip(est, ps)]).T
            ax.errorbar([p.delta_key * shift for p in ps], est, yerr=np.nan_to_num(err), fmt=_MARKERS[j % 6],
                        ms=4, capsize=2, color=_COLOURS[i % len(_COLOURS)],
                        label=f"{level_text(agg, lv)}, f = {f:g} Hz")
    ax.set(xscale="log", ylim=(-0.05, 1.05), xlabel=delta_label(agg), ylabel="fraction of decided runs drifting")
    ax.set_title("fraction drifting (Wilson 95 % interval)", fontsize=9)
    legend_below(ax)
    ax = axes[3]
    drew = False
    for j, f in enumerate(all_freqs):
        free = [(r.R_sigma, r.eta / r.eta_pred_measured) for r in agg.runs
                if r.drifting and r.eta_pred_measured and r.freq == f]
        if free:
            ax.plot(*zip(*free), _MARKERS[j % 6], ms=4, color="tab:blue", alpha=0.7,
                    label=f"fit-free, f = {f:g} Hz")
            drew = True
    for j, f in enumerate(all_freqs):
        fitted = [(r.R_sigma, r.eta / r.eta_pred) for r in agg.runs if r.drifting and r.eta_pred and r.freq == f]
        if fitted:
            ax.plot(*zip(*fitted), _MARKERS[j % 6], ms=4, mfc="none", color="tab:grey", alpha=0.7,
                    label=f"the fit's, f = {f:g} Hz")
            drew = True
    if drew:
        ax.axhline(1.0, color="k", ls="--", lw=0.8, label="the letter (1)")
        legend_below(ax)
    else:  # drifting runs without a prediction each: a summary of vane_dem < 0.3 keeps none per run
        note(ax, "no drifting run with a prediction" if any(r.drifting for r in agg.runs) else "no drifting run")
    ax.set(xscale="log", yscale="log", xlabel=R_SIGMA, ylabel="viscosity ratio η_DEM / η_pred")
    ax.set_title("each drifting run's η_DEM / η_pred", fontsize=9)
    fig.suptitle("over replicas: thin lines one replica each, dots the median", fontsize=8)
    return tidy_log_ticks(fig)


def elastic_drift_figure(agg: FigureInputs, ax=None) -> Figure | None:
    """Strain per cycle over delta / G against s / sqrt(1 - s^2) per drifting run, and the letter's line.

    s = sigma0 / sigma_D measured (no fit), G the replica's lock-in modulus;
    the letter's line is ``(sigma_dot_rms / (f delta)) x``, 4x for a triangle.
    Draws on ``ax`` if given; None when no run has a measured sigma_D.
    """
    runs = [r for r in agg.runs if r.s_factor is not None]
    if not runs:
        return None
    if ax is None:
        fig, (ax,) = panels(1, cols=1, size=(6.0, 3.6))
    else:
        fig = ax.figure
    levels = sorted({r.level for r in runs})
    for i, lv in enumerate(levels):
        pts = [(r.s_factor, r.elastic_drift) for r in runs if r.level == lv and r.drifting and r.elastic_drift]
        if pts:
            ax.plot(*zip(*pts), "o", ms=3, color=_COLOURS[i % len(_COLOURS)], alpha=0.8,
                    label=level_text(agg, lv))
    others = [(r.s_factor, r.elastic_drift) for r in runs if not r.drifting and r.elastic_drift and r.elastic_drift > 0]
    if others:  # the runs that do not drift (yet), for scale: their strain per cycle is the hold's creep or noise
        ax.plot(*zip(*others), "o", ms=3, mfc="none", color="tab:grey", alpha=0.7, label="not drifting (undecided)")
    slopes = [r.elastic_drift_letter / r.s_factor for r in runs if r.elastic_drift_letter and r.s_factor]
    x = np.array([min(r.s_factor for r in runs) / 2, max(r.s_factor for r in runs) * 2])
    ax.plot(x, float(np.median(slopes)) * x, "k--", lw=0.8, label="the letter, (σ̇_rms/fδ) x")
    if not any(r.drifting and r.elastic_drift for r in runs):
        note(ax, "no drifting run")
    ax.set(xscale="log", yscale="log", xlabel="distance to the threshold s/√(1−s²), s = σ0/σ_D measured",
           ylabel="elastic drift: strain per cycle / (δ/G)")
    legend_beside(ax)
    return tidy_log_ticks(fig)


def _only(agg: FigureInputs, keep) -> FigureInputs:
    """``agg`` with only the runs that ``keep`` accepts (for one panel)."""
    from dataclasses import replace

    return replace(agg, runs=tuple(r for r in agg.runs if keep(r)))
