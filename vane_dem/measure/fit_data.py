"""What the fluidity fit is fed: the records (:class:`FitRecord`) and their prepared form (:class:`RecordData`).

A :class:`FitRecord` is what the caller has: a record's stress and strain
samples and the stress that drove it.  :func:`prepare_records` turns each
into a frozen :class:`RecordData` -- the fitted window (thinned if asked),
the stress history sampled once for the integrator, the noise scale that
divides its residuals, and the index of the initial fluidity it shares.
SI units: t in s, stress in Pa, strain dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..fluidity import stress
from .fit_propagators import Prepared

#: fewest samples a record's fit window may hold, and fewest bins a binned record may have
MIN_SAMPLES, MIN_BINS = 8, 4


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
    bins : array, optional
        Edges of time bins, s (increasing): the fit then compares the mean
        strain in each bin, model against record, instead of every sample
        (e.g. one bin per modulation period: the secular drift the model
        claims to describe, without the within-period response it does not).
        Samples outside the bins are not fitted; empty bins are dropped.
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
    bins: np.ndarray | None = None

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
    average : array (n_bins, len(t)) or None
        Bin means of the samples (:attr:`FitRecord.bins`); None: every sample is fitted.
    target : array
        What the model is compared with: the recorded strain at ``t``, or its bin means.
    """

    name: str
    t: np.ndarray
    prepared: Prepared
    gamma: np.ndarray
    noise: float
    sigma: np.ndarray
    group: int
    average: np.ndarray | None = None
    target: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of fitted values (samples, or bins)."""
        return len(self.t) if self.average is None else self.average.shape[0]

    def observe(self, gm: np.ndarray) -> np.ndarray:
        """The fitted values of model strains ``gm`` on ``t`` (rows: one per initial fluidity)."""
        return gm if self.average is None else gm @ self.average.T

    def observed(self) -> np.ndarray:
        """The record's fitted values: its strain at ``t``, or their bin means."""
        return self.gamma if self.target is None else self.target


#: bins per decade of the time since the load, over a hold (the creep the model claims to be logarithmic)
HOLD_BINS_PER_DECADE = 16


def hold_and_period_bins(t_load: float, t0: float, t1: float, t_mod: float, freq: float) -> np.ndarray:
    """Bin edges (s) of a record fitted from ``t0`` to ``t1`` (s): log bins over its hold, one per modulation period.

    The hold, from ``t0`` to the modulation's start ``t_mod`` (``t_mod >=
    t1``: a creep record, all hold): :data:`HOLD_BINS_PER_DECADE` bins a
    decade of the time since the load at ``t_load``, what the model's
    logarithmic creep is a statement about.  The modulation, at ``freq``
    (Hz): one bin per whole period, its mean strain -- the secular drift,
    without the within-period response (the vane's inertia, the lag of the
    contacts) that a first-order model without inertia does not describe.
    A last partial period is left out.
    """
    t_mod = min(t_mod, t1)
    edges: list[float] = []
    if t_mod > t0 > t_load:
        n_log = max(1, math.ceil(HOLD_BINS_PER_DECADE * math.log10((t_mod - t_load) / (t0 - t_load))))
        edges = list(t_load + np.geomspace(t0 - t_load, t_mod - t_load, n_log + 1))
    if freq > 0 and t1 > t_mod:
        n_per = int(math.floor((t1 - t_mod) * freq + 1e-9))
        edges += list(t_mod + np.arange(1 if edges else 0, n_per + 1) / freq)
    return np.asarray(edges)


#: model outputs per bin of a binned record: the bin's mean from this many of its samples, evenly spaced
BIN_OUTPUTS = 10


def per_bin(avg: np.ndarray, n: int) -> np.ndarray:
    """Indices of at most ``n`` evenly spaced samples of each bin of ``avg`` (midpoints of ``n`` equal parts), sorted.

    The model's bin mean needs far fewer points than the record's (which
    carries the noise): over a whole period of a periodic response the
    equispaced mean is exact for every harmonic below ``n``, and what the
    higher ones leave is the same in every period, i.e. a strain offset,
    which the fit projects out; the midpoints keep a drift within the bin
    from biasing the mean.  Cost: the integrator's nodes, 10 per
    period instead of the record's 80 or more.
    """
    out = []
    for row in avg:
        idx = np.flatnonzero(row)
        k = min(n, len(idx))
        out.append(idx[np.unique(np.floor((np.arange(k) + 0.5) * len(idx) / k).astype(int))])
    return np.unique(np.concatenate(out))


def breakpoints(hist: stress.Sampled, rtol: float = 1e-9) -> stress.Sampled:
    """The same piecewise-linear stress without its collinear samples (Pa, s).

    A triangle modulation sampled finely is linear between its corners: the
    integrator needs nodes only there (and at the outputs); every other
    sample is a node that costs a Magnus step and changes nothing.  A sample
    is kept where the slope changes by more than ``rtol`` of the largest
    slope (and the end points).
    """
    t, v = hist.t, hist.values
    slope = np.diff(v) / np.diff(t)
    scale = max(float(np.max(np.abs(slope))), 1e-300)
    bend = np.abs(np.diff(slope)) > rtol * scale
    keep = np.concatenate([[True], bend, [True]])
    return stress.Sampled(t[keep], v[keep])


def bin_means(t: np.ndarray, edges) -> np.ndarray:
    """The matrix whose rows average the samples at ``t`` (s) in each non-empty bin of ``edges`` (s)."""
    e = np.asarray(edges, dtype=float)
    if e.ndim != 1 or len(e) < 2 or not np.all(np.diff(e) > 0):
        raise InputError("bins", f"{len(np.atleast_1d(e))} edges", "need at least 2 strictly increasing bin edges, s")
    # a sample on an edge (to rounding: edges computed as t_mod + k / f) opens the bin, never closes the one before
    tol = 1e-6 * float(np.min(np.diff(t))) if len(t) > 1 else 0.0
    b = np.searchsorted(e, t + tol, side="right") - 1
    inside = (b >= 0) & (b < len(e) - 1)
    rows = [np.flatnonzero(inside & (b == k)) for k in range(len(e) - 1)]
    rows = [r for r in rows if len(r)]
    avg = np.zeros((len(rows), len(t)))
    for k, r in enumerate(rows):
        avg[k, r] = 1.0 / len(r)
    return avg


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
        scale is taken from the full-resolution window.  A record with
        ``bins`` is not thinned (its bins average the full window) and its
        noise scale is that of its bin means.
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
        if rec.bins is not None:
            avg = bin_means(t, rec.bins)
            if avg.shape[0] < MIN_BINS:
                raise InputError(f"record {rec.name}", f"{avg.shape[0]} bins",
                                 f"needs at least {MIN_BINS} non-empty bins in its fit window")
            target = avg @ g  # the record's bin means over every sample
            keep = per_bin(avg, BIN_OUTPUTS)
            avg_model = bin_means(t[keep], rec.bins)
            hist = breakpoints(rec.history())
            data.append(RecordData(rec.name, t[keep], Prepared(t[keep], hist, max_step), g[keep], noise_scale(target),
                                   s[keep], group, avg_model, target))
            continue
        w = noise_scale(g)  # before thinning: the full-resolution record
        if max_samples is not None and len(t) > max_samples:
            keep = np.unique(np.round(np.linspace(0, len(t) - 1, max_samples)).astype(int))
            t, s, g = t[keep], s[keep], g[keep]
        data.append(RecordData(rec.name, t, Prepared(t, rec.history(), max_step), g, w, s, group))
    return tuple(data), groups
