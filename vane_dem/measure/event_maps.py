"""Space-time maps of rearrangement events, drawn from the results of :class:`~vane_dem.measure.rearrangements.Rearrangements`.

Plotting only: the analysis computes the maps (events m^-3 s^-1 per radial,
vertical and (r, z) bin), :func:`event_maps_figure` draws them into a Figure
and returns it, and the caller saves it (:func:`plot_event_maps` does both).
"""

from __future__ import annotations

import numpy as np


def event_maps_figure(results, *, title: str | None = None, fig=None):
    """Space-time maps of the events, drawn into ``fig`` (or a new Figure) and returned; nothing is saved.

    Panels: the rate density in the shell against time; its radial profile
    against time (r, t); its vertical profile against time (z, t); its
    time-averaged (r, z) map.  Colours are events m^-3 s^-1.

    Parameters
    ----------
    results : MDAnalysis.analysis.results.Results
        ``Rearrangements(...).run().results``.
    title : str, optional
        Figure title.
    fig : matplotlib.figure.Figure, optional
        Where to draw (four panels and three colour bars); default a new
        constrained-layout Figure, 10 x 7 in.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    t = results.times
    half = 0.5 * np.nanmedian(np.diff(t)) if len(t) > 1 else 0.5
    t_edges = np.concatenate([t - half, [t[-1] + half]]) if len(t) else np.array([0.0, 1.0])
    mm_r, mm_z = 1e3 * results.r_edges, 1e3 * results.z_edges

    if fig is None:
        fig = Figure(figsize=(10, 7), layout="constrained")
    ax = fig.subplots(2, 2)
    ax[0, 0].plot(t, results.rate, ".-")
    ax[0, 0].set(xlabel="time t [s]", ylabel="event rate [m$^{-3}$ s$^{-1}$]", title="events in the shell")
    panels = [
        (ax[0, 1], t_edges, mm_r, np.ma.masked_invalid(results.map_rt).T, "time t [s]", "radius r [mm]", "(r, t)"),
        (ax[1, 0], t_edges, mm_z, np.ma.masked_invalid(results.map_zt).T, "time t [s]", "height z [mm]", "(z, t)"),
        (ax[1, 1], mm_r, mm_z, np.asarray(results.map_rz).T, "radius r [mm]", "height z [mm]", "(r, z), time average"),
    ]
    for a, xe, ye, c, xl, yl, tl in panels:
        m = a.pcolormesh(xe, ye, c, shading="flat", vmin=0.0)
        a.set(xlabel=xl, ylabel=yl, title=tl)
        fig.colorbar(m, ax=a, label="event rate [m$^{-3}$ s$^{-1}$]")
    if title:
        fig.suptitle(title)
    return fig


def plot_event_maps(results, path, *, title: str | None = None):
    """:func:`event_maps_figure` saved to ``path`` (format from the suffix) through :func:`vane_dem.storage.save_figure`.

    For scripts that want the file at once; the study draws with
    :func:`event_maps_figure` and lets :mod:`vane_dem.study.products.per_replica` save.

    Returns
    -------
    Path
        The written file.
    """
    from ..storage import save_figure

    return save_figure(event_maps_figure(results, title=title), path, dpi=100)
