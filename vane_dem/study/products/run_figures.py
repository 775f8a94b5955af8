"""The study's per-run figures: one panel per modulated run (or per run), drawn from :class:`~vane_dem.study.per_replica.results.StudyResults`.

As in :mod:`vane_dem.study.products.figures`, each ``*_figure`` function fills the
Figure it is given or a new one and returns it (None with nothing to draw);
each ``draw_*`` function draws one run's data on one Axes.  Nothing is saved
here.  SI units; strain is dimensionless.

* :func:`drift_figure` -- the per-period mean strain of each modulated run,
  the detected linear-creep window shaded and the fitted drift line;
* :func:`lissajous_figure` -- stress against strain over the last periods of
  each modulated run, strain trend removed, with the lock-in's G' and G'';
* :func:`torque_figure` -- the applied and the contact torque of each run and
  their sum (what accelerates the vane and the hanging mass).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ... import dem, storage
from ...measure import creep, replicas
from .figures import STRAIN, STRESS, TIME, figure_legend, panels, run_title
from ..specify.plan import RunSpec, creep_name
from ..per_replica.results import ModulatedPoint, StudyResults

#: whole periods at the end of each modulated run drawn as a Lissajous loop
LISSAJOUS_PERIODS = 3


def modulated_runs(res: StudyResults) -> list[tuple[ModulatedPoint, RunSpec, storage.Record]]:
    """Each complete modulated point with its run and record, in plan order."""
    runs = {r.name: r for r in res.runs}
    return [(p, runs[p.name], res.records[p.name]) for p in res.points
            if p.complete and p.name in runs and p.name in res.records]


def per_run_panels(res: StudyResults, fig: Figure | None, size: tuple[float, float], draw) -> Figure | None:
    """A panel per complete modulated run: ``draw(ax, point, record, t_mod, t_end)``; None without one."""
    mods = modulated_runs(res)
    if not mods:
        return None
    fig, axes = panels(len(mods), fig=fig, cols=3, size=size)
    for ax, (p, run, rec) in zip(axes, mods):
        t_mod = dem.drive.modulation_start(run.scene)
        draw(ax, p, rec, t_mod, t_mod + run.scene.protocol.modulation_time)  # the run's own length
        ax.xaxis.set_major_locator(MaxNLocator(5))  # a small panel's time labels apart, not run together
    return fig


def point_title(p: ModulatedPoint) -> str:
    """``σ0 = .. Pa, δ = .. Pa, f = .. Hz``."""
    return f"σ0 = {p.sigma0:.3g} Pa, δ = {p.delta:.3g} Pa, f = {p.freq:g} Hz"


def draw_drift(ax, p: ModulatedPoint, rec: storage.Record, t_mod: float, t_end: float,
               hold: storage.Record | None = None) -> None:
    """One modulated run's per-period mean strain, its linear-creep window and the fitted drift line.

    Parameters
    ----------
    ax : Axes
    p : ModulatedPoint
        The run's point; ``p.drift`` gives the window (``t_start``,
        ``t_end``, s) and the slope ``gamma_dot_inf`` (1/s).
    rec : Record
        Its record (``time`` s, ``gamma``).
    t_mod, t_end : float
        Start and end of the modulation, s: the periods the drift was measured on.
    hold : Record, optional
        The creep hold at the same sigma0: its means over the window's
        periods are drawn shifted onto the line's start, so the two slopes
        compare (the hold's is what logarithmic creep alone gives).
    """
    d, period = p.drift, 1.0 / p.freq
    c, m = creep.period_means(rec["time"], rec["gamma"], t_mod, period, t_end)
    # strain since the first period: the drift is 1e-6 of a strain of 1e-2, which absolute tick labels
    # cannot show on a shared footing (matplotlib gave some panels an offset, others seven digits)
    m = m - m[0] if len(m) else m
    ax.axvspan(d.t_start, d.t_end, color="tab:orange", alpha=0.15, zorder=0,
               label="linear-creep window" if d.linear else "last half (no steady regime found)")
    ax.plot(c, m, ".", color="0.25", ms=3, label="period means")
    inside = (c >= d.t_start) & (c <= d.t_end)
    if not inside.any():
        _drift_labels(ax, p)
        return
    # the fitted line's offset is not stored; with the slope fixed the least-squares offset is the mean residual
    c0 = float(np.mean(m[inside] - d.gamma_dot_inf * c[inside]))
    tt = np.array([d.t_start, d.t_end])
    ax.plot(tt, c0 + d.gamma_dot_inf * tt, "-", color="tab:blue", lw=1.2,
            label="fitted drift γ̇∞ (its value in the panel's title)")
    if hold is not None:
        ch, mh = creep.period_means(hold["time"], hold["gamma"], t_mod, period, t_end)  # shifted below
        w = (ch >= d.t_start) & (ch <= d.t_end)
        if w.any():
            # shifted onto the line's start: the hold's strain level differs, its slope over the window is the point
            shift = c0 + d.gamma_dot_inf * ch[w][0] - mh[w][0]
            ax.plot(ch[w], mh[w] + shift, "-", color="tab:red", lw=0.9, label="hold, same periods (shifted)")
    _drift_labels(ax, p)


def _drift_labels(ax, p: ModulatedPoint) -> None:
    d = p.drift
    # padded: the y axis's scale factor (1e-6) sits above the axes, under the title
    ax.set_title(f"{point_title(p)}\nγ̇∞ = {d.gamma_dot_inf:.3g} 1/s, 95 % [{d.ci[0]:.2g}, {d.ci[1]:.2g}]",
                 fontsize=8, pad=12)
    ax.set_xlabel("period centre, " + TIME, fontsize=7)
    ax.set_ylabel(f"period-mean {STRAIN} since the first period", fontsize=7)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(0, 0), useOffset=False)
    ax.yaxis.get_offset_text().set_fontsize(7)
    ax.tick_params(labelsize=7)


def drift_figure(res: StudyResults, fig: Figure | None = None) -> Figure | None:
    """:func:`draw_drift` for every complete modulated run, one legend below them all; None without one."""
    fig = per_run_panels(res, fig, (3.6, 2.8), lambda ax, p, rec, t0, t1:
                         draw_drift(ax, p, rec, t0, t1, res.records.get(creep_name(p.sigma0))))
    if fig is not None:
        figure_legend(fig, fig.axes[0])  # the same kinds of line on every panel
    return fig


def draw_lissajous(ax, p: ModulatedPoint, rec: storage.Record, t_mod: float, t_end: float,
                   periods: int = LISSAJOUS_PERIODS) -> replicas.LockIn:
    """Stress against strain over the last ``periods`` whole periods of one modulated run, its G' written on it.

    The strain's secular trend is removed (a straight line through the
    per-period means of the window) so the loop closes; the dashed line has
    the lock-in's in-phase slope G' (:func:`vane_dem.measure.replicas.lock_in`
    over the same periods).

    Parameters
    ----------
    ax : Axes
    p : ModulatedPoint
    rec : Record
        ``time`` (s), ``sigma`` (Pa), ``gamma``.
    t_mod, t_end : float
        Start and end of the modulation, s.
    periods : int
        Whole periods drawn (fewer if the modulation holds fewer).

    Returns
    -------
    LockIn
        The lock-in over the drawn periods (NaN moduli if too few samples).
    """
    t, s, g = rec["time"], rec["sigma"], rec["gamma"]
    period = 1.0 / p.freq
    t_end = min(t_end, float(t[-1]))
    n = min(periods, int(math.floor((t_end - t_mod) / period + 1e-9)))
    t_from = t_end - n * period
    lock = replicas.lock_in(t, s, g, p.freq, t_from, t_end)
    sel = (t >= t_from - 1e-12) & (t <= t_end + 1e-12)
    c, m = creep.period_means(t, g, t_from, period, t_end)
    trend = np.polyval(np.polyfit(c, m, 1), t[sel]) if len(c) >= 2 else np.full(sel.sum(), m[0] if len(m) else 0.0)
    gd = g[sel] - trend
    ax.plot(gd, s[sel], color="tab:green", lw=0.9, label=f"last {n} periods")
    if math.isfinite(lock.G_storage) and gd.size:
        xx = np.array([gd.min(), gd.max()])
        ax.plot(xx, float(np.mean(s[sel])) + lock.G_storage * xx, "k--", lw=0.8, label="slope G′")
    ax.text(0.03, 0.97, f"G′ = {lock.G_storage:.3g} Pa\nG″ = {lock.G_loss:.3g} Pa", transform=ax.transAxes,
            va="top", ha="left", fontsize=7, bbox=dict(fc="white", ec="0.7", alpha=0.8))
    ax.set_title(point_title(p), fontsize=8)
    ax.set_xlabel("strain less its drift, γ − trend", fontsize=7)
    ax.set_ylabel(STRESS, fontsize=7)
    ax.tick_params(labelsize=7)
    return lock


def lissajous_figure(res: StudyResults, fig: Figure | None = None, periods: int = LISSAJOUS_PERIODS) -> Figure | None:
    """:func:`draw_lissajous` for every complete modulated run; None without one."""
    fig = per_run_panels(res, fig, (3.3, 2.9), lambda ax, p, rec, t0, t1: draw_lissajous(ax, p, rec, t0, t1, periods))
    if fig is not None:
        figure_legend(fig, fig.axes[0])  # the same lines on every panel: one legend, below them
    return fig


def torque_unit(peak: float) -> tuple[float, str]:
    """``(factor, unit)`` that puts a torque of size ``peak`` (N m) between 1 and 1000 of an SI-prefixed N m."""
    for factor, unit in ((1.0, "N m"), (1e3, "mN m"), (1e6, "µN m"), (1e9, "nN m"), (1e12, "pN m")):
        if peak * factor >= 1.0:
            return factor, unit
    return 1e12, "pN m"


def draw_torque(ax, name: str, rec: storage.Record, factor: float = 1.0, unit: str = "N m",
                title: str | None = None) -> None:
    """One run's applied torque, the grains' contact torque on the vane and their sum, against time.

    The sum is what accelerates the vane with the hanging mass (I_zz dω/dt);
    a record without ``torque_contact`` shows the applied torque alone.
    ``factor`` converts N m to ``unit``; ``title`` is the panel's (default ``name``).
    """
    t, Ta = rec["time"], rec["torque_applied"]
    ax.plot(t, factor * Ta, color="tab:blue", lw=0.9, label="applied (drive)")
    if "torque_contact" in rec.timeseries:
        Tc = rec["torque_contact"]
        ax.plot(t, factor * Tc, color="tab:red", lw=0.9, label="contact (grains on vane)")
        ax.plot(t, factor * (Ta + Tc), color="0.3", lw=0.7, label="sum (= I_zz dω/dt)")
    ax.axhline(0, color="0.6", lw=0.5)
    ax.set_title(title or name, fontsize=8)
    ax.set_xlabel(TIME, fontsize=7)
    ax.set_ylabel(f"torque [{unit}]", fontsize=7)
    ax.tick_params(labelsize=7)


def torque_figure(res: StudyResults, fig: Figure | None = None) -> Figure | None:
    """:func:`draw_torque` for every run with a record, in plan order, on one SI-prefixed scale; None without one."""
    named = [r.name for r in res.runs if r.name in res.records]
    if not named:
        return None
    peak = max(float(np.max(np.abs(res.records[n]["torque_applied"]), initial=0.0)) for n in named)
    factor, unit = torque_unit(peak)
    fig, axes = panels(len(named), fig=fig, cols=3, size=(3.4, 2.6))
    for ax, n in zip(axes, named):
        draw_torque(ax, n, res.records[n], factor, unit, title=run_title(res, n))
    figure_legend(fig, axes[0])  # the same lines on every panel: one legend, below them
    return fig

