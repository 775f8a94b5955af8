"""Small readings of DEM records: the static threshold.

The creep and drift rates are in :mod:`vane_dem.measure.creep`.

These work on :class:`vane_dem.storage.Record` objects of kind ``dem_run``.
"""

from __future__ import annotations

import numpy as np

from ..storage import Record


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

