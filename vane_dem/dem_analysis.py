"""Small readings of DEM records: static threshold, creep rate.

These work on :class:`vane_dem.storage.Record` objects of kind ``dem_run``.
"""

from __future__ import annotations

import numpy as np

from .storage import Record


def threshold_stress(rec: Record, strain: float | None = None) -> float:
    """Static threshold sigma_Y (Pa) from a stress ramp: sigma when gamma first exceeds ``strain``.

    Parameters
    ----------
    rec : Record
        A ramp run (``protocol.stop_strain`` > 0 stops it right after yield).
    strain : float, optional
        Yield criterion on gamma (dimensionless); defaults to the scene's
        ``protocol.stop_strain``, else 0.01.

    Returns
    -------
    float
        sigma_Y in Pa, or NaN if gamma never exceeded ``strain``.
    """
    if strain is None:
        strain = rec.meta.get("scene", {}).get("protocol", {}).get("stop_strain") or 0.01
    above = np.flatnonzero(np.abs(rec["gamma"]) > strain)
    return float(rec["sigma"][above[0]]) if above.size else float("nan")


def mean_strain_rate(rec: Record, t_start: float, t_end: float | None = None) -> float:
    """Mean strain rate (1/s) between two times, from a linear fit of gamma(t)."""
    t = rec["time"]
    sel = (t >= t_start) & (t <= (t[-1] if t_end is None else t_end))
    if sel.sum() < 2:
        return float("nan")
    return float(np.polyfit(t[sel], rec["gamma"][sel], 1)[0])
