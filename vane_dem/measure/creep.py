"""Reading creep records: period means, the linear-creep regime and its strain rate.

Pure functions of arrays (SI units: t in s, gamma dimensionless, rates 1/s).

Why per-period means
--------------------
Under a stress modulation the strain oscillates elastically at the forcing
frequency, with an amplitude (delta/G) that is usually far larger than the
secular drift gained in one period.  Averaging gamma over *whole* periods
removes the oscillation exactly (for a periodic response) whatever its shape,
so the per-period means ``m_k`` lie on the drift line
``m_k = c + gamma_dot_inf t_k`` plus fluctuations.  The means are computed
from the cumulative trapezoid integral of the record interpolated at the
period boundaries, so the sampling grid need not divide the period.

The strain-rate estimator
-------------------------
``gamma_dot_inf`` is the least-squares slope of the period means over the
linear-creep window.  Its uncertainty comes from a moving-block bootstrap of
the residuals about that line: blocks of consecutive periods are resampled,
so short-range correlations between periods (avalanches lasting a few
periods, slow wobble) are kept in the resampled series and widen the
interval honestly; an independent-residual formula would not.  The interval
is ``slope +- t_{0.975, n-2} * se``, with ``se`` the bootstrap standard
deviation corrected by ``sqrt(n / (n - 2))`` for the two fitted constants.

The linear-creep regime
-----------------------
After the modulation starts the strain rate relaxes (the fluidity moves
towards its secular-drift value f*).  The regime is *detected* as the
earliest start, among 0, 10, ..., 50 % of the modulated periods, after which
the slopes of the first and second halves of the remaining window agree
within their combined 95 % uncertainty.  If no start passes, the last half is
used and the result says the rate is still changing.

Resolution
----------
A drift is *resolved* when the interval excludes zero (``lo > 0``).  The
half-width of the interval is the smallest drift the run length can resolve
(``resolution``); a record whose estimate is below it is reported as such,
with no viscosity (``eta`` would be an artefact of the noise).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from ..errors import InputError, require_positive


def period_means(t: np.ndarray, y: np.ndarray, t_start: float, period: float, t_end: float | None = None):
    """Means of ``y`` over whole periods ``[t_start + k P, t_start + (k+1) P)``.

    Parameters
    ----------
    t, y : array
        Samples (s, any unit); ``y`` is taken as linear between samples.
    t_start : float
        Start of the first period, s.
    period : float
        Period P, s.
    t_end : float, optional
        Periods must end by then (default: the last sample).

    Returns
    -------
    centres, means : array
        Period centres (s) and the means of ``y`` over each whole period.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    period = require_positive("period", period)
    t_end = t[-1] if t_end is None else min(float(t_end), t[-1])
    t_start = max(float(t_start), t[0])
    n = int(math.floor((t_end - t_start) / period + 1e-9))
    if n < 1:
        return np.empty(0), np.empty(0)
    edges = t_start + period * np.arange(n + 1)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (y[1:] + y[:-1]))])
    # the integral of a piecewise-linear y up to any time is quadratic inside an interval
    i = np.clip(np.searchsorted(t, edges, side="right") - 1, 0, len(t) - 2)
    dt = edges - t[i]
    slope = (y[i + 1] - y[i]) / (t[i + 1] - t[i])
    integ = cum[i] + y[i] * dt + 0.5 * slope * dt * dt
    means = np.diff(integ) / period
    return 0.5 * (edges[1:] + edges[:-1]), means


def _ols(x: np.ndarray, y: np.ndarray):
    xm = x - x.mean()
    b = float(np.dot(xm, y - y.mean()) / np.dot(xm, xm))
    c = float(y.mean() - b * x.mean())
    return b, c


def _block_length(res: np.ndarray) -> int:
    """Bootstrap block length (periods): n^(1/3), or twice the integrated correlation time if longer."""
    n = len(res)
    r = res - res.mean()
    var = float(np.dot(r, r))
    tau = 1.0
    if var > 0:
        for k in range(1, max(2, n // 4)):
            rho = float(np.dot(r[:-k], r[k:])) / var
            if rho <= 0:
                break
            tau += 2.0 * rho
    return max(1, int(round(n ** (1.0 / 3.0))), int(math.ceil(2.0 * tau)))


def _block_bootstrap_se(x: np.ndarray, y: np.ndarray, n_boot: int, block: int | None, rng) -> tuple[float, float, int]:
    """OLS slope of y(x) and its moving-block-bootstrap standard error."""
    n = len(x)
    b, c = _ols(x, y)
    res = y - (c + b * x)
    L = block or _block_length(res)
    L = min(L, max(1, n // 3))
    n_blocks = int(math.ceil(n / L))
    # circular blocks: every period is drawn equally often, the high-leverage ends included
    starts = rng.integers(0, n, size=(n_boot, n_blocks))
    idx = ((starts[:, :, None] + np.arange(L)[None, None, :]) % n).reshape(n_boot, -1)[:, :n]
    rstar = res[idx]
    # residuals of a mean-zero bootstrap series: recentre so the line stays the reference
    rstar = rstar - rstar.mean(axis=1, keepdims=True)
    xm = x - x.mean()
    slopes = b + (rstar @ xm) / np.dot(xm, xm)
    # residuals under-disperse by the two fitted constants, and recentred blocks by about one block more
    se = float(np.std(slopes, ddof=1)) * math.sqrt(n / max(n - 2 - L, 1))
    return b, se, L


@dataclass(frozen=True)
class DriftEstimate:
    """The linear-creep strain rate of one modulated record.

    Attributes
    ----------
    gamma_dot_inf : float
        Slope of the per-period mean strain over the linear-creep window, 1/s.
    stderr : float
        Its block-bootstrap standard error, 1/s.
    ci : (float, float)
        95 % confidence interval, 1/s.
    resolution : float
        Half-width of the interval: the smallest drift this run can resolve, 1/s.
    resolved : bool
        True when the interval excludes zero.
    linear : bool
        True when a window with a steady rate was detected.
    t_start, t_end : float
        The window used, s.
    n_periods : int
        Number of whole periods in the window.
    block : int
        Bootstrap block length, periods.
    note : str
        Plain-language verdict (regime, resolution).
    """

    gamma_dot_inf: float
    stderr: float
    ci: tuple[float, float]
    resolution: float
    resolved: bool
    linear: bool
    t_start: float
    t_end: float
    n_periods: int
    block: int
    note: str

    def as_dict(self) -> dict:
        d = asdict(self)
        d["ci"] = list(self.ci)
        return d


def drift_rate(t, gamma, t_start: float, period: float, *, t_end: float | None = None, level: float = 0.95,
               n_boot: int = 2000, block: int | None = None, min_periods: int = 6, detect: bool = True,
               seed: int = 0) -> DriftEstimate:
    """Linear-creep strain rate gamma_dot_inf with a block-bootstrap confidence interval.

    Parameters
    ----------
    t, gamma : array
        Record times (s) and shear strain (dimensionless).
    t_start : float
        Start of the modulation (first period), s.
    period : float
        Modulation period 1/f_sigma, s (for noise forcing, a correlation time).
    t_end : float, optional
        End of the modulation, s (default: the last sample).
    level : float
        Confidence level of the interval.
    n_boot : int
        Bootstrap resamples.
    block : int, optional
        Block length in periods (default n^(1/3)).
    min_periods : int
        Fewest periods a window may hold.
    detect : bool
        Detect the linear-creep window (else use every period).
    seed : int
        Seed of the bootstrap (results are reproducible).

    Returns
    -------
    DriftEstimate
    """
    rng = np.random.default_rng(seed)
    c, m = period_means(t, gamma, t_start, period, t_end)
    n = len(c)
    if n < max(min_periods, 4):
        raise InputError("modulation", f"{n} whole periods",
                         f"need at least {max(min_periods, 4)} whole modulation periods to measure a drift; "
                         f"lengthen protocol.modulation_time or raise the frequency")
    k0, linear = 0, not detect
    if detect:
        linear = False
        for frac in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5):
            k = int(round(frac * n))
            rest = n - k
            if rest < 2 * max(3, min_periods // 2):
                break
            h = rest // 2
            b1, s1, _ = _block_bootstrap_se(c[k:k + h], m[k:k + h], 400, block, rng)
            b2, s2, _ = _block_bootstrap_se(c[k + h:], m[k + h:], 400, block, rng)
            if abs(b1 - b2) <= stats.norm.ppf(0.5 + level / 2) * math.hypot(s1, s2):
                k0, linear = k, True
                break
        if not linear:
            k0 = n // 2
    x, y = c[k0:], m[k0:]
    b, se, L = _block_bootstrap_se(x, y, n_boot, block, rng)
    # the variance is estimated from about n/L independent blocks: that, not n - 2, is its dof
    q = float(stats.t.ppf(0.5 + level / 2, df=max(len(x) // L - 1, 1)))
    half = q * se
    lo, hi = b - half, b + half
    resolved = bool(lo > 0)
    parts = []
    if linear:
        parts.append(f"linear creep from t = {x[0] - period / 2:.4g} s ({len(x)} periods)")
    else:
        parts.append(f"no steady linear-creep regime detected: the strain rate still changes at the end of the run "
                     f"(last {len(x)} periods used)")
    if resolved:
        parts.append(f"drift {b:.3g} 1/s resolved ({100 * level:.0f} % CI [{lo:.3g}, {hi:.3g}] 1/s)")
    else:
        parts.append(f"the measured drift {b:.3g} 1/s is below what the run length can resolve "
                     f"(resolution +-{half:.3g} 1/s; the {100 * level:.0f} % CI [{lo:.3g}, {hi:.3g}] contains 0)")
    return DriftEstimate(b, se, (lo, hi), half, resolved, linear, float(x[0] - period / 2), float(x[-1] + period / 2),
                         len(x), L, "; ".join(parts))


@dataclass(frozen=True)
class LogCreep:
    """Fit ``gamma = c0 + c1 ln(t - t_load)`` of a creep hold.

    Attributes
    ----------
    c1, c1_stderr : float
        Logarithmic creep coefficient (strain per e-fold of time) and its standard error.
    c0 : float
        Strain at t - t_load = 1 s.
    r2_log, r2_lin : float
        Fraction of the strain variance explained by the log law and by a
        straight line in t (a creep hold should favour the log law).
    """

    c1: float
    c1_stderr: float
    c0: float
    r2_log: float
    r2_lin: float

    def as_dict(self) -> dict:
        return asdict(self)


def log_creep(t, gamma, t_load: float, t_from: float | None = None) -> LogCreep:
    """Logarithmic-creep fit of a hold at constant stress.

    Parameters
    ----------
    t, gamma : array
        Times (s) and strain.
    t_load : float
        Time the stress reached sigma0, s (the log origin).
    t_from : float, optional
        Fit from this time on (default: just after the load).
    """
    t = np.asarray(t, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    sel = t > (t_load if t_from is None else max(t_from, t_load))
    x, y = np.log(t[sel] - t_load), gamma[sel]
    if len(x) < 4:
        raise InputError("hold", f"{len(x)} samples", "need at least 4 samples after the load for a creep fit")
    b, c = _ols(x, y)
    res = y - (c + b * x)
    sst = float(np.sum((y - y.mean()) ** 2)) or 1e-300
    se = math.sqrt(float(np.sum(res**2)) / max(len(x) - 2, 1) / float(np.sum((x - x.mean()) ** 2)))
    bl, cl = _ols(t[sel], y)
    r2_lin = 1 - float(np.sum((y - (cl + bl * t[sel])) ** 2)) / sst
    return LogCreep(b, se, c, 1 - float(np.sum(res**2)) / sst, r2_lin)
