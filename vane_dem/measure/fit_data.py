"""What the fluidity fit is fed: the records (:class:`FitRecord`) and their prepared form (:class:`RecordData`).

A :class:`FitRecord` is what the caller has: a record's stress and strain
samples and the stress that drove it.  :func:`prepare_records` turns each
into a frozen :class:`RecordData` -- the fitted window (thinned if asked),
the stress history sampled once for the integrator, the noise scale that
divides its residuals, and the index of the initial fluidity it shares.
SI units: t in s, stress in Pa, strain dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..fluidity import stress
from .fit_propagators import Prepared

#: fewest samples a record's fit window may hold
MIN_SAMPLES = 8


@dataclass(frozen=True)
class FitRecord:
    """One record to fit.

    Parameters
    ----------
    name : str
    t : array
        Sample times, s (strictly increasing).
    sigma : array
        Recorded stress, Pa.
    gamma : array
        Recorded strain.
    t_fit : float
        Fit from this time on, s (e.g. just after the load step).
    kind : str
        ``"creep"`` or ``"modulated"`` (only for reporting).
    stress_t, stress_values : array, optional
        The applied stress on a finer grid than the record (s, Pa), to drive
        the model; default: the recorded ``sigma`` samples.
    f0_group : str, optional
        Records with the same group share one fitted initial fluidity (e.g.
        runs loaded identically from the same packing, whose records agree
        until the modulation starts); default: the record's own ``name``.
    """

    name: str
    t: np.ndarray
    sigma: np.ndarray
    gamma: np.ndarray
    t_fit: float = 0.0
    kind: str = "modulated"
    stress_t: np.ndarray | None = None
    stress_values: np.ndarray | None = None
    f0_group: str | None = None

    def history(self) -> stress.Sampled:
        """The stress that drives the model, linear between its samples."""
        if self.stress_t is not None:
            return stress.Sampled(self.stress_t, self.stress_values)
        return stress.Sampled(self.t, self.sigma)

    def window(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times (s), stress (Pa) and strain of the samples at and after ``t_fit``."""
        sel = self.t >= self.t_fit
        return self.t[sel], self.sigma[sel], self.gamma[sel]


@dataclass(frozen=True)
class RecordData:
    """One record as the fit uses it.

    Attributes
    ----------
    name : str
        The record's name.
    t : array
        Fitted sample times, s (the window, thinned if asked).
    prepared : Prepared
        The driving stress sampled once on ``t``'s integration nodes.
    gamma : array
        Recorded strain at ``t``.
    noise : float
        Strain noise scale dividing the residuals (from the full-resolution window).
    sigma : array
        Recorded stress at ``t``, Pa.
    group : int
        Index of the initial fluidity (f0 group) this record shares.
    """

    name: str
    t: np.ndarray
    prepared: Prepared
    gamma: np.ndarray
    noise: float
    sigma: np.ndarray
    group: int

    @property
    def n(self) -> int:
        """Number of fitted samples."""
        return len(self.t)


def noise_scale(gamma: np.ndarray) -> float:
    """Sample-to-sample strain noise of a record: the RMS of its second differences over sqrt(6).

    Model-free (a smooth response has small second differences); floored at
    1e-3 of the strain range so that a noiseless record does not weigh
    without bound.
    """
    if len(gamma) < 4:
        return max(float(np.ptp(gamma)), 1e-12)
    d2 = np.diff(gamma, 2)
    # second differences of white noise have variance 6 s^2
    s = float(np.sqrt(np.mean(d2**2) / 6.0))
    return max(s, 1e-3 * float(np.ptp(gamma)), 1e-15)


def f0_groups(records: list[FitRecord]) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """The f0 groups in order of first appearance, and each record's group index."""
    groups: list[str] = []
    index = []
    for rec in records:
        key = rec.f0_group or rec.name
        if key not in groups:
            groups.append(key)
        index.append(groups.index(key))
    return tuple(groups), tuple(index)


def prepare_records(records: list[FitRecord], max_step: float | None = None,
                    max_samples: int | None = None) -> tuple[tuple[RecordData, ...], tuple[str, ...]]:
    """Window, thin and sample every record once; return them with the names of their f0 groups.

    Parameters
    ----------
    records : list of FitRecord
    max_step : float, optional
        Largest integration step, s.
    max_samples : int, optional
        Thin each window to at most this many samples (evenly, the first
        kept); the driving stress keeps its full resolution, and the noise
        scale is taken from the full-resolution window.
    """
    if not records:
        raise InputError("records", 0, "need at least one record to fit")
    groups, index = f0_groups(records)
    data = []
    for rec, group in zip(records, index):
        t, s, g = rec.window()
        if len(t) < MIN_SAMPLES:
            raise InputError(f"record {rec.name}", f"{len(t)} samples",
                             f"needs at least {MIN_SAMPLES} samples in its fit window")
        w = noise_scale(g)  # before thinning: the full-resolution record
        if max_samples is not None and len(t) > max_samples:
            keep = np.unique(np.round(np.linspace(0, len(t) - 1, max_samples)).astype(int))
            t, s, g = t[keep], s[keep], g[keep]
        data.append(RecordData(rec.name, t, Prepared(t, rec.history(), max_step), g, w, s, group))
    return tuple(data), groups
